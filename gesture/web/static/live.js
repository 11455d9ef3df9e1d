// The live page: the microphone (echo cancellation, noise suppression and gain control off) streamed
// as 32-bit float PCM through the streaming server's WebSocket protocol (docs/streaming.md), each
// frame that comes back drawn as it arrives, and the latency from speech to drawn frame on screen.
// After the stream ends the session replays with its speech and saves as BVH. `window.live` holds
// the page's state for tests and benchmarks (docs/viewer.md).
"use strict";

const MESSAGE_S = 0.02; // seconds of audio per message sent
const PERCENTILE = 0.5; // the latency shown: this quantile of the frames timed so far
const MARGIN = 0.3; // the camera frames the first pose's box grown by this share of its size
const MS = 1000;
const WAV_HEADER_BYTES = 44; // RIFF, fmt and data chunk headers of a plain WAV
const WAV_FLOAT = 3; // WAVE_FORMAT_IEEE_FLOAT

const $ = (id) => document.getElementById(id);
const say = (text, kind = "note") => { $("status").className = kind; $("status").textContent = text; };
const params = new URLSearchParams(location.search);
const urlToken = params.get("token"); // read once, then taken out of the address bar and history
if (urlToken !== null) {
  const kept = new URLSearchParams(location.search);
  kept.delete("token");
  history.replaceState(null, "", location.pathname + (kept.toString() ? `?${kept}` : "") + location.hash);
}

const live = (window.live = {
  state: "idle", error: null, sampleRate: null, sent: [], captured: [], frames: [], arrivals: [],
  latencies: [], algorithmicLatency: null, skeleton: null, hierarchy: null, firstDrawMs: null,
});

function quantile(values, q) {
  const sorted = [...values].sort((a, b) => a - b);
  return sorted[Math.min(sorted.length - 1, Math.floor(q * sorted.length))];
}

function captureTime(sample) {
  // performance.now() when the block holding sample index `sample` reached the page.
  let low = 0, high = live.captured.length - 1;
  if (high < 0 || live.captured[high][0] <= sample) return null;
  while (low < high) { const mid = (low + high) >> 1; if (live.captured[mid][0] > sample) high = mid; else low = mid + 1; }
  return live.captured[low][1];
}

function fail(text) {
  live.error = text;
  live.state = "failed";
  say(`${text}. Press "Start speaking" to try again.`, "error");
  finishCapture();
  closeSocket();
  $("start").disabled = false;
}

let capture = null, socket = null, pending = [], pendingLength = 0, sentLength = 0, untimed = [];

function closeSocket() {
  // No more of this socket's messages are stored or drawn.
  if (!socket) return;
  socket.onmessage = socket.onerror = socket.onclose = null;
  if (socket.readyState <= WebSocket.OPEN) socket.close();
}

function send(force) {
  if (!pendingLength || (!force && pendingLength < MESSAGE_S * live.sampleRate)) return;
  const message = new Float32Array(pendingLength);
  let at = 0;
  for (const block of pending) { message.set(block, at); at += block.length; }
  pending = []; pendingLength = 0;
  if (socket.readyState !== WebSocket.OPEN) return;
  socket.send(message.buffer);
  live.sent.push(message);
  sentLength += message.length;
}

function onBlock(block) {
  if (live.state !== "streaming") return;
  pending.push(block);
  pendingLength += block.length;
  live.captured.push([sentLength + pendingLength, performance.now()]);
  send(false);
}

function onMessage(event) {
  let message;
  try { message = JSON.parse(event.data); } catch { return fail("the server sent a message that is not JSON"); }
  if (message.type === "hierarchy") {
    live.hierarchy = message;
    live.skeleton = Gesture.parseHierarchy(message.bvh);
    live.algorithmicLatency = message.algorithmic_latency_s;
    live.state = "streaming";
    say(`streaming ${live.sampleRate} Hz to ${socket.url}: speak`);
  } else if (message.type === "frames") {
    for (const frame of message.frames) {
      live.frames[frame.index] = frame.values;
      live.arrivals[frame.index] = performance.now();
      untimed.push(frame.index);
    }
  } else if (message.type === "error") {
    fail(`the server refused the stream: ${message.message}`);
  } else if (message.type === "end") {
    live.state = "ended";
    finishCapture();
    $("start").disabled = false;
    say(`stream ended: ${message.frames} frames. Replay it, or save it as BVH and its speech as WAV ` +
      "(both in one folder, python -m gesture.view input=live.bvh plays them).");
    const text = Gesture.bvhText(live.hierarchy.bvh, live.frames);
    $("save").href = URL.createObjectURL(new Blob([text], { type: "text/plain" }));
    $("save").hidden = false;
    $("save-wav").href = URL.createObjectURL(new Blob([wavBytes(sentSamples(), live.sampleRate)], { type: "audio/wav" }));
    $("save-wav").hidden = false;
    $("replay").disabled = false;
  }
}

async function start() {
  // A new session: what the last one sent, received and measured is dropped.
  Object.assign(live, { state: "starting", error: null, sent: [], captured: [], frames: [], arrivals: [], latencies: [],
    hierarchy: null });
  pending = []; pendingLength = 0; sentLength = 0;
  closeSocket(); // the last session's socket: its late close must not fail this one
  stopReplay();
  $("start").disabled = true;
  $("replay").disabled = true;
  $("save").hidden = true;
  $("save-wav").hidden = true;
  untimed = [];
  say("asking for the microphone...");
  let media;
  try {
    media = await navigator.mediaDevices.getUserMedia({ audio: { echoCancellation: false, noiseSuppression: false,
      autoGainControl: false, channelCount: 1 } });
  } catch (error) {
    return fail(`no microphone: ${error.message}`);
  }
  const context = new AudioContext();
  try {
    await context.audioWorklet.addModule("/static/capture.js");
  } catch (error) {
    media.getTracks().forEach((track) => track.stop());
    context.close();
    return fail(`cannot reach the streaming server at ${location.host} (is gesture.serve running?): ${error.message}`);
  }
  const tap = new AudioWorkletNode(context, "gesture-capture");
  const silent = context.createGain();
  silent.gain.value = 0;
  context.createMediaStreamSource(media).connect(tap).connect(silent).connect(context.destination);
  tap.port.onmessage = (event) => onBlock(event.data);
  capture = { media, context };
  live.sampleRate = context.sampleRate;
  const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/`;
  socket = new WebSocket(url);
  socket.onopen = () => {
    const header = { sample_rate: live.sampleRate, channels: 1, format: "f32le" };
    const token = $("token").value || urlToken;
    socket.send(JSON.stringify(token ? { ...header, token } : header));
    live.state = "connected";
    say(`connected to ${url}; waiting for the skeleton`);
  };
  socket.onmessage = onMessage;
  socket.onerror = () => {
    if (live.state === "ended") return;
    fail(`cannot reach the streaming server at ${url}: is gesture.serve running, and does its allowed_origins ` +
      `hold this page's origin ${location.origin}? (a refused Origin looks the same to the page)`);
  };
  socket.onclose = (event) => {
    if (live.state === "ended" || live.state === "failed") return;
    fail(`the connection closed before the stream's end: ${event.code}${event.reason ? ` (${event.reason})` : ""}`);
  };
  $("stop").disabled = false;
}

function finishCapture() {
  if (!capture) return;
  capture.media.getTracks().forEach((track) => track.stop());
  capture.context.close();
  capture = null;
  $("stop").disabled = true;
}

function stop() {
  if (live.state === "starting" || live.state === "connected") {
    // Before the skeleton: nothing was streamed; the session ends here.
    live.state = "stopped";
    finishCapture();
    closeSocket();
    $("start").disabled = false;
    say("stopped before the stream began; press \"Start speaking\" to begin again");
    return;
  }
  if (live.state !== "streaming") return;
  send(true);
  live.state = "stopping";
  finishCapture();
  socket.send(JSON.stringify({ type: "end" }));
  say("stopped; waiting for the last frames");
}

let replay = null;

function sentSamples() {
  // Every sample sent, in order, as one Float32Array.
  const samples = new Float32Array(live.sent.reduce((n, m) => n + m.length, 0));
  let at = 0;
  for (const message of live.sent) { samples.set(message, at); at += message.length; }
  return samples;
}

function wavBytes(samples, rate) {
  // A mono 32-bit float WAV (format 3) of `samples`, bit for bit what was sent.
  const header = new DataView(new ArrayBuffer(WAV_HEADER_BYTES));
  const text = (at, word) => { for (let i = 0; i < word.length; i++) header.setUint8(at + i, word.charCodeAt(i)); };
  const bytes = samples.length * 4;
  text(0, "RIFF"); header.setUint32(4, WAV_HEADER_BYTES - 8 + bytes, true); text(8, "WAVE");
  text(12, "fmt "); header.setUint32(16, 16, true); header.setUint16(20, WAV_FLOAT, true); header.setUint16(22, 1, true);
  header.setUint32(24, rate, true); header.setUint32(28, rate * 4, true); header.setUint16(32, 4, true);
  header.setUint16(34, 32, true); text(36, "data"); header.setUint32(40, bytes, true);
  return new Blob([header.buffer, samples.buffer]);
}

function stopReplay() {
  if (!replay) return;
  replay.source.onended = null;
  replay.source.stop();
  replay.context.close();
  replay = null;
}

function startReplay() {
  stopReplay(); // one playback at a time
  const samples = sentSamples();
  const context = new AudioContext({ sampleRate: live.sampleRate });
  const buffer = context.createBuffer(1, samples.length, live.sampleRate);
  buffer.copyToChannel(samples, 0);
  const source = context.createBufferSource();
  source.buffer = buffer;
  source.connect(context.destination);
  source.start();
  replay = { context, source, began: context.currentTime };
  source.onended = () => { replay = null; context.close(); };
}

function main() {
  const scene = new Gesture.Scene($("scene"));
  $("renderer").textContent = scene.painter.name;
  $("start").onclick = () => start().catch((error) => fail(`the stream could not start: ${error.message}`));
  $("stop").onclick = stop;
  $("replay").onclick = startReplay;
  $("reset").onclick = () => scene.reset();
  let shown = -1, framed = false;
  const draw = () => {
    const fps = live.hierarchy ? live.hierarchy.fps : 0;
    // Every frame received is timed at the first refresh after its arrival, the refresh that draws
    // it or a newer one (only the newest is drawn): from its speech's capture to now.
    if (live.state === "streaming") {
      for (const k of untimed) {
        const spoken = captureTime(Math.ceil((k / fps) * live.sampleRate));
        if (spoken !== null) live.latencies.push((performance.now() - spoken) / MS);
      }
    }
    untimed = [];
    const index = replay ? Math.min(live.frames.length - 1, Math.floor((replay.context.currentTime - replay.began) * fps)) : live.frames.length - 1;
    if (index >= 0 && live.frames[index] && (index !== shown || replay)) {
      const points = Gesture.jointPositions(live.skeleton, live.frames[index]);
      if (!framed) {
        const [min, max] = Gesture.boundsOf([points]), grow = max.map((v, a) => (v - min[a]) * MARGIN);
        scene.setBounds(min.map((v, a) => v - grow[a]), max.map((v, a) => v + grow[a]));
        framed = true;
      }
      scene.draw([{ points, parents: live.skeleton.parents, color: Gesture.COLORS[0] }]);
      if (!replay && index !== shown && live.state === "streaming" && live.firstDrawMs === null) {
        live.firstDrawMs = performance.now();
      }
      shown = index;
    } else if (!framed) {
      scene.draw([]);
    }
    if (live.latencies.length) {
      const last = live.latencies[live.latencies.length - 1];
      $("latency").textContent = `latency speech to drawn frame: ${Math.round(quantile(live.latencies, PERCENTILE) * MS)} ms median, ` +
        `${Math.round(last * MS)} ms last (algorithmic ${Math.round(live.algorithmicLatency * MS)} ms)`;
    }
    live.shown = shown;
    requestAnimationFrame(draw);
  };
  requestAnimationFrame(draw);
  Object.assign(live, {
    start, stop, scene,
    sentBase64: () => {
      let text = "";
      for (const message of live.sent) { const bytes = new Uint8Array(message.buffer); for (let i = 0; i < bytes.length; i++) text += String.fromCharCode(bytes[i]); }
      return btoa(text);
    },
    positionsOf: (k) => Gesture.jointPositions(live.skeleton, live.frames[k]),
  });
  if (params.get("autostart") === "1") $("start").onclick();
}

main();
