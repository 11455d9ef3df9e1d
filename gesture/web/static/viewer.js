// The viewer page: the figures of /figures.json, their joint positions (/positions/K, float32,
// computed by the server's forward kinematics) drawn frame by frame, the frame chosen by the
// speech's clock (the audio element's currentTime), or by a silent clock where no figure has speech.
// `window.viewer` holds the page's state for tests and benchmarks (docs/viewer.md).
"use strict";

const SPACING = 1.5; // side by side: figures this many of the widest figure's widths apart
const FRAME_EPSILON = 1e-6; // frame = floor(t * fps + FRAME_EPSILON): t = 10 s at 30 fps is frame 300
const BOUNDS_STRIDE = 10; // the camera frames every this-many-th frame of each motion
const LABEL_GAP = 8; // CSS pixels between a figure's floor point and its label, and between labels
const LABEL_LINE = 16; // CSS pixels between overlaid figures' labels, stacked
const LABEL_MIN_PIXELS = 40; // a label is never cut narrower than this

class SilentClock {
  // A clock of the page's own where there is no speech: the same calls as an audio element's.
  constructor(duration) { Object.assign(this, { duration, offset: 0, started: null, playbackRate: 1 }); }
  get currentTime() {
    const t = this.started === null ? this.offset : this.offset + ((performance.now() - this.started) / 1000) * this.playbackRate;
    return Math.min(t, this.duration);
  }
  set currentTime(t) { this.offset = t; if (this.started !== null) this.started = performance.now(); }
  get paused() { return this.started === null || this.currentTime >= this.duration; }
  play() { if (this.currentTime >= this.duration) this.offset = 0; this.started = performance.now(); return Promise.resolve(); }
  pause() { this.offset = this.currentTime; this.started = null; }
  setRate(rate) { this.offset = this.currentTime; if (this.started !== null) this.started = performance.now(); this.playbackRate = rate; }
}

class SpeechClock {
  // The speech's audio element as the clock, and past the speech's end a silent clock that carries
  // on to `duration` (the longest motion), so motion longer than its speech stays reachable.
  constructor(audio, duration) {
    Object.assign(this, { audio, duration, silent: new SilentClock(duration), beyond: false });
    audio.addEventListener("ended", () => {
      if (this.duration <= audio.duration) return;
      this.beyond = true;
      this.silent.currentTime = audio.duration;
      this.silent.play();
    });
  }
  get currentTime() { return this.beyond ? this.silent.currentTime : this.audio.currentTime; }
  set currentTime(t) {
    const playing = !this.paused;
    this.silent.pause();
    this.beyond = t >= this.audio.duration;
    if (this.beyond) { this.audio.pause(); this.silent.currentTime = t; if (playing) this.silent.play(); }
    else { this.audio.currentTime = t; if (playing) this.audio.play(); }
  }
  get paused() { return this.beyond ? this.silent.paused : this.audio.paused; }
  play() {
    if (this.beyond && this.silent.currentTime < this.duration) return this.silent.play();
    if (this.beyond) this.audio.currentTime = 0;
    this.beyond = false;
    return this.audio.play();
  }
  pause() { this.audio.pause(); this.silent.pause(); }
  setRate(rate) { this.audio.playbackRate = rate; this.silent.setRate(rate); }
}

const $ = (id) => document.getElementById(id);

function note(text, kind = "note") {
  const line = document.createElement("div");
  line.className = kind;
  line.textContent = text;
  $("notes").appendChild(line);
}

async function fetchOrSay(url, what) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${what}: HTTP ${response.status}`);
  return response;
}

function layout(figures, overlay) {
  // Each figure's offset [x, 0, z]: its root's mean floor position moved to its slot.
  const widths = figures.map((f) => { const [min, max] = Gesture.boundsOf([f.positions]); return max[0] - min[0]; });
  const spacing = SPACING * Math.max(...widths, 1);
  return figures.map((f, i) => {
    let cx = 0, cz = 0;
    const joints = f.parents.length;
    for (let k = 0; k < f.frames; k++) { cx += f.positions[k * joints * 3]; cz += f.positions[k * joints * 3 + 2]; }
    const slot = overlay ? 0 : (i - (figures.length - 1) / 2) * spacing;
    return [slot - cx / f.frames, 0, -cz / f.frames];
  });
}

function framePoints(figure, frame, offset) {
  const joints = figure.parents.length, start = frame * joints * 3, points = new Array(joints * 3);
  for (let i = 0; i < joints * 3; i++) points[i] = figure.positions[start + i] + offset[i % 3];
  return points;
}

async function main() {
  const scene = new Gesture.Scene($("scene"));
  const viewer = (window.viewer = { ready: false, drawn: 0, drawMs: 0, firstFrameMs: null, error: null,
    sceneMs: performance.now() });
  $("renderer").textContent = scene.painter.name;
  const { figures, notes } = await (await fetchOrSay("/figures.json", "the figures")).json();
  for (const line of notes || []) note(line);
  for (const [i, figure] of figures.entries()) {
    figure.positions = new Float32Array(await (await fetchOrSay(`/positions/${i}`, figure.label)).arrayBuffer());
    figure.color = Gesture.COLORS[i % Gesture.COLORS.length];
  }
  const duration = Math.max(...figures.map((f) => f.frames / f.fps));
  const voiced = figures.findIndex((f) => f.audio);
  let clock = new SilentClock(duration);
  if (voiced >= 0) {
    const audio = new Audio(URL.createObjectURL(await (await fetchOrSay(`/audio/${voiced}`, "the speech")).blob()));
    const playable = await new Promise((done) => {
      audio.addEventListener("loadedmetadata", () => done(true), { once: true });
      audio.addEventListener("error", () => done(false), { once: true });
    });
    if (playable) {
      clock = new SpeechClock(audio, duration);
      if (audio.duration < duration - FRAME_EPSILON) {
        note(`the speech ends at ${audio.duration.toFixed(2)} s; a silent clock carries on to the longest motion's end, ${duration.toFixed(2)} s`);
      }
    } else {
      note(`${figures[voiced].label}: the browser cannot play its speech file; it plays silent`);
    }
  }
  viewer.fetchedMs = performance.now();
  for (const figure of figures) {
    if (!figure.audio) note(`${figure.label}: no speech beside it or in a sibling wav/ folder; it plays silent`);
  }
  if (figures.filter((f) => f.audio).length > 1) {
    note(`the clock and the sound are ${figures[voiced].label}'s speech`);
  }
  const hidden = new URLSearchParams(location.search).get("figures") === "none";
  let offsets = layout(figures, false);
  const frame = () => {
    const sampled = figures.map((f, i) => {
      const points = [];
      for (let k = 0; k < f.frames; k += BOUNDS_STRIDE) points.push(...framePoints(f, k, offsets[i]));
      return points;
    });
    scene.setBounds(...Gesture.boundsOf(sampled));
  };
  frame();
  $("scrub").max = duration;
  $("scrub").step = 1 / Math.max(...figures.map((f) => f.fps));
  $("play").onclick = () => (clock.paused ? clock.play() : clock.pause());
  $("scrub").oninput = () => { clock.currentTime = Number($("scrub").value); };
  $("speed").onchange = () => clock.setRate(Number($("speed").value));
  $("overlay").onchange = () => { offsets = layout(figures, $("overlay").checked); frame(); };
  $("reset").onclick = () => scene.reset();
  window.addEventListener("keydown", (e) => {
    if (e.target !== document.body) return; // a focused control handles its own keys
    if (e.key === "r") scene.reset();
    if (e.key === " ") { e.preventDefault(); $("play").onclick(); }
  });
  const labels = figures.map((f) => {
    const label = document.createElement("div");
    label.className = "label";
    // Break opportunities after each "/" (<wbr>, no text), so that a label too wide for its slot
    // wraps at its folders and stays whole.
    f.label.split("/").forEach((part, k, parts) => {
      label.append(k < parts.length - 1 ? `${part}/` : part);
      if (k < parts.length - 1) label.append(document.createElement("wbr"));
    });
    label.title = f.label;
    label.style.color = `rgb(${f.color.map((c) => Math.round(c * 255)).join(",")})`;
    $("labels").appendChild(label);
    return label;
  });
  Object.assign(viewer, {
    play: () => clock.play(), pause: () => clock.pause(), seek: (t) => { clock.currentTime = t; },
    setSpeed: (rate) => clock.setRate(rate), figures, duration, scene, clock,
  });
  const draw = () => {
    const began = performance.now();
    const t = clock.currentTime;
    const shown = figures.map((f) => Math.max(0, Math.min(f.frames - 1, Math.floor(t * f.fps + FRAME_EPSILON))));
    scene.draw(hidden ? [] : figures.map((f, i) => ({ points: framePoints(f, shown[i], offsets[i]), parents: f.parents, color: f.color, unboned: f.unboned })));
    const pixels = figures.map((f, i) => scene.project([offsets[i][0] + f.positions[shown[i] * f.parents.length * 3], 0, offsets[i][2] + f.positions[shown[i] * f.parents.length * 3 + 2]]));
    const overlaid = $("overlay").checked;
    pixels.forEach((pixel, i) => {
      if (!pixel) return;
      // Each label fits its slot: the gap to its nearest neighbour's (overlaid: stacked, the canvas's width).
      const gaps = overlaid ? [] : pixels.filter((p, k) => p && k !== i).map((p) => Math.abs(p[0] - pixel[0]));
      const width = Math.max(LABEL_MIN_PIXELS, Math.min($("scene").clientWidth, ...gaps) - LABEL_GAP);
      Object.assign(labels[i].style, { left: `${pixel[0]}px`, top: `${pixel[1] + LABEL_GAP + (overlaid ? i * LABEL_LINE : 0)}px`,
        maxWidth: `${width}px` });
    });
    Object.assign(viewer, { time: t, frames: shown, frame: shown[0], offsets, playing: !clock.paused });
    viewer.drawn += 1;
    viewer.drawMs += performance.now() - began;
    if (viewer.firstFrameMs === null) viewer.firstFrameMs = performance.now();
    if (document.activeElement !== $("scrub")) $("scrub").value = t;
    $("play").textContent = clock.paused ? "Play" : "Pause";
    $("clock").textContent = `${t.toFixed(2)} s, frame ${shown[0]}`;
    viewer.ready = true;
    requestAnimationFrame(draw);
  };
  viewer.state = () => ({ ...scene.state(), time: viewer.time, frame: viewer.frame, frames: viewer.frames,
    offsets: viewer.offsets, drawn: viewer.drawn, firstFrameMs: viewer.firstFrameMs, playing: viewer.playing, ready: viewer.ready });
  requestAnimationFrame(draw);
}

main().catch((error) => {
  window.viewer = Object.assign(window.viewer || {}, { error: String(error) });
  note(`cannot show the motion: ${error.message} (is gesture.view still running?)`, "error");
});
