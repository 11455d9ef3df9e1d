// The scene both pages draw: stick figures (bones as lines, joints as points) over a floor grid,
// seen by one orbiting perspective camera. WebGL where the browser has it, else a 2D canvas that
// projects with the same matrices. No libraries: every number the camera uses is readable
// (`Scene.state()`), so a test can project our forward kinematics' joints as the page does.
"use strict";

const Gesture = (window.Gesture = window.Gesture || {});

Gesture.COLORS = [[0.85, 0.28, 0.06], [0.1, 0.44, 0.76], [0.17, 0.54, 0.24], [0.61, 0.21, 0.71]];
Gesture.BACKGROUND = [0.96, 0.96, 0.94];
const GRID_COLOR = [0.78, 0.78, 0.78];
const FIELD_OF_VIEW = Math.PI / 4; // vertical, radians
const JOINT_PIXELS = 6; // a joint's point size in CSS pixels
const GRID_LINES = 20; // lines each way on the floor
const START_PITCH = 0.15; // radians above the horizon
const FRAMING = 1.05; // the camera's distance: this many times the distance at which the bounds' sphere
// (radius: half the box's diagonal) just fits the narrower of the vertical and horizontal fields of view
const DEFAULT_BOUNDS = { min: [-50, 0, -50], max: [50, 180, 50] }; // before any motion: a person's box, cm
const ORBIT_PER_PIXEL = 0.01; // radians of orbit per dragged pixel
const ZOOM_PER_WHEEL = 0.001; // log-distance per wheel delta unit
const PITCH_LIMIT = 1.5; // radians

function lookAt(eye, target) {
  // Column-major view matrix of a camera at `eye` looking at `target`, Y up.
  const f = normalize(sub(target, eye));
  const s = normalize(cross(f, [0, 1, 0]));
  const u = cross(s, f);
  return [s[0], u[0], -f[0], 0, s[1], u[1], -f[1], 0, s[2], u[2], -f[2], 0,
    -dot(s, eye), -dot(u, eye), dot(f, eye), 1];
}

function perspective(fov, aspect, near, far) {
  const t = 1 / Math.tan(fov / 2);
  return [t / aspect, 0, 0, 0, 0, t, 0, 0, 0, 0, (far + near) / (near - far), -1,
    0, 0, (2 * far * near) / (near - far), 0];
}

function multiply(a, b) {
  const out = new Array(16).fill(0);
  for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) for (let k = 0; k < 4; k++) {
    out[c * 4 + r] += a[k * 4 + r] * b[c * 4 + k];
  }
  return out;
}

const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const normalize = (a) => { const n = Math.hypot(...a) || 1; return [a[0] / n, a[1] / n, a[2] / n]; };

const VERTEX = `attribute vec3 position; uniform mat4 mvp; uniform float pointSize;
void main() { gl_Position = mvp * vec4(position, 1.0); gl_PointSize = pointSize; }`;
const FRAGMENT = `precision mediump float; uniform vec3 color;
void main() { gl_FragColor = vec4(color, 1.0); }`;

class WebGLPainter {
  constructor(gl) {
    this.gl = gl;
    const program = gl.createProgram();
    for (const [kind, source] of [[gl.VERTEX_SHADER, VERTEX], [gl.FRAGMENT_SHADER, FRAGMENT]]) {
      const shader = gl.createShader(kind);
      gl.shaderSource(shader, source);
      gl.compileShader(shader);
      gl.attachShader(program, shader);
    }
    gl.linkProgram(program);
    gl.useProgram(program);
    this.where = { mvp: gl.getUniformLocation(program, "mvp"), color: gl.getUniformLocation(program, "color"),
      pointSize: gl.getUniformLocation(program, "pointSize") };
    this.buffer = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.buffer);
    const position = gl.getAttribLocation(program, "position");
    gl.enableVertexAttribArray(position);
    gl.vertexAttribPointer(position, 3, gl.FLOAT, false, 0, 0);
    const info = gl.getExtension("WEBGL_debug_renderer_info");
    this.name = "webgl: " + (info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER));
  }
  begin(width, height, mvp) {
    const gl = this.gl;
    gl.viewport(0, 0, width, height);
    gl.clearColor(...Gesture.BACKGROUND, 1);
    gl.clear(gl.COLOR_BUFFER_BIT);
    gl.uniformMatrix4fv(this.where.mvp, false, new Float32Array(mvp));
  }
  lines(points, color) { this.shape(points, color, this.gl.LINES, 1); }
  points(points, color, size) { this.shape(points, color, this.gl.POINTS, size); }
  shape(points, color, mode, size) {
    const gl = this.gl;
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(points), gl.STREAM_DRAW);
    gl.uniform3fv(this.where.color, color);
    gl.uniform1f(this.where.pointSize, size);
    gl.drawArrays(mode, 0, points.length / 3);
  }
}

class CanvasPainter {
  // The 2D fallback: the same projection, done here per point.
  constructor(context) { this.context = context; this.name = "2d canvas"; }
  begin(width, height, mvp) {
    Object.assign(this, { width, height, mvp });
    this.context.fillStyle = css(Gesture.BACKGROUND);
    this.context.fillRect(0, 0, width, height);
  }
  toPixels(points) {
    const out = [];
    for (let i = 0; i < points.length; i += 3) {
      out.push(projectWith(this.mvp, [points[i], points[i + 1], points[i + 2]], this.width, this.height));
    }
    return out;
  }
  lines(points, color) {
    const ctx = this.context, pixels = this.toPixels(points);
    ctx.strokeStyle = css(color);
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (let i = 0; i + 1 < pixels.length; i += 2) {
      if (pixels[i] && pixels[i + 1]) { ctx.moveTo(...pixels[i]); ctx.lineTo(...pixels[i + 1]); }
    }
    ctx.stroke();
  }
  points(points, color, size) {
    const ctx = this.context;
    ctx.fillStyle = css(color);
    for (const p of this.toPixels(points)) if (p) ctx.fillRect(p[0] - size / 2, p[1] - size / 2, size, size);
  }
}

const css = (c) => `rgb(${c.map((v) => Math.round(v * 255)).join(",")})`;

function projectWith(mvp, p, width, height) {
  // Pixel (x, y) from the canvas's top left of world point p; null behind the camera.
  const x = mvp[0] * p[0] + mvp[4] * p[1] + mvp[8] * p[2] + mvp[12];
  const y = mvp[1] * p[0] + mvp[5] * p[1] + mvp[9] * p[2] + mvp[13];
  const w = mvp[3] * p[0] + mvp[7] * p[1] + mvp[11] * p[2] + mvp[15];
  return w <= 0 ? null : [((x / w + 1) / 2) * width, ((1 - y / w) / 2) * height];
}

Gesture.Scene = class Scene {
  // A canvas's scene: `setBounds(min, max)` frames the camera on a box, `draw(figures)` paints the
  // grid and each figure {points: [x, y, z, ...] per joint, parents, color, unboned: joints whose
  // bones to their children are not drawn}; mouse drag orbits,
  // the wheel zooms, `reset()` frames again. `?renderer=2d` in the URL forces the 2D fallback.
  constructor(canvas) {
    this.canvas = canvas;
    const force2d = new URLSearchParams(location.search).get("renderer") === "2d";
    const gl = force2d ? null : canvas.getContext("webgl", { preserveDrawingBuffer: true, antialias: false });
    this.painter = gl ? new WebGLPainter(gl) : new CanvasPainter(canvas.getContext("2d"));
    this.bounds = { min: DEFAULT_BOUNDS.min, max: DEFAULT_BOUNDS.max };
    this.reset();
    let dragging = null;
    canvas.addEventListener("pointerdown", (e) => { dragging = [e.clientX, e.clientY]; });
    window.addEventListener("pointerup", () => { dragging = null; });
    window.addEventListener("pointermove", (e) => {
      if (!dragging) return;
      this.yaw -= (e.clientX - dragging[0]) * ORBIT_PER_PIXEL;
      this.pitch = Math.max(-PITCH_LIMIT, Math.min(PITCH_LIMIT, this.pitch + (e.clientY - dragging[1]) * ORBIT_PER_PIXEL));
      dragging = [e.clientX, e.clientY];
    });
    canvas.addEventListener("wheel", (e) => { e.preventDefault(); this.distance *= Math.exp(e.deltaY * ZOOM_PER_WHEEL); });
  }
  setBounds(min, max) { this.bounds = { min, max }; this.reset(); }
  reset() {
    const { min, max } = this.bounds;
    this.target = [(min[0] + max[0]) / 2, (min[1] + max[1]) / 2, (min[2] + max[2]) / 2];
    this.radius = Math.hypot(...sub(max, min)) / 2;
    const aspect = this.canvas.clientWidth / this.canvas.clientHeight || 1;
    const horizontal = 2 * Math.atan(Math.tan(FIELD_OF_VIEW / 2) * aspect);
    this.distance = (FRAMING * this.radius) / Math.sin(Math.min(FIELD_OF_VIEW, horizontal) / 2);
    this.yaw = 0;
    this.pitch = START_PITCH;
  }
  matrices() {
    const { canvas } = this;
    const eye = [this.target[0] + this.distance * Math.cos(this.pitch) * Math.sin(this.yaw),
      this.target[1] + this.distance * Math.sin(this.pitch),
      this.target[2] + this.distance * Math.cos(this.pitch) * Math.cos(this.yaw)];
    const view = lookAt(eye, this.target);
    const projection = perspective(FIELD_OF_VIEW, canvas.width / canvas.height, this.distance / 100, this.distance * 10);
    return { view, projection, mvp: multiply(projection, view) };
  }
  resize() {
    const ratio = window.devicePixelRatio || 1;
    const width = Math.round(this.canvas.clientWidth * ratio), height = Math.round(this.canvas.clientHeight * ratio);
    if (this.canvas.width !== width || this.canvas.height !== height) Object.assign(this.canvas, { width, height });
  }
  grid() {
    const { min, max } = this.bounds, step = (2 * this.radius) / GRID_LINES, points = [];
    const cx = (min[0] + max[0]) / 2, cz = (min[2] + max[2]) / 2, half = (GRID_LINES / 2) * step;
    for (let i = 0; i <= GRID_LINES; i++) {
      const a = -half + i * step;
      points.push(cx + a, 0, cz - half, cx + a, 0, cz + half, cx - half, 0, cz + a, cx + half, 0, cz + a);
    }
    return points;
  }
  draw(figures) {
    this.resize();
    const { mvp } = this.matrices();
    this.painter.begin(this.canvas.width, this.canvas.height, mvp);
    this.painter.lines(this.grid(), GRID_COLOR);
    for (const figure of figures) {
      const bones = [];
      const unboned = new Set(figure.unboned || []);
      figure.parents.forEach((parent, j) => {
        if (parent >= 0 && !unboned.has(parent)) for (const k of [parent, j]) bones.push(figure.points[3 * k], figure.points[3 * k + 1], figure.points[3 * k + 2]);
      });
      this.painter.lines(bones, figure.color);
      this.painter.points(figure.points, figure.color, JOINT_PIXELS * (window.devicePixelRatio || 1));
    }
  }
  project(p) {
    // CSS pixels from the canvas's top left of world point p (null behind the camera).
    return projectWith(this.matrices().mvp, p, this.canvas.clientWidth, this.canvas.clientHeight);
  }
  state() {
    const { view, projection } = this.matrices(), box = this.canvas.getBoundingClientRect();
    return { view, projection, renderer: this.painter.name,
      canvas: { left: box.left, top: box.top, width: box.width, height: box.height } };
  }
};

Gesture.boundsOf = function (pointSets) {
  // [min, max] over every [x, y, z, ...] array of `pointSets`, the floor (y = 0) included.
  const min = [Infinity, 0, Infinity], max = [-Infinity, 0, -Infinity];
  for (const points of pointSets) {
    for (let i = 0; i < points.length; i += 3) {
      for (let a = 0; a < 3; a++) { min[a] = Math.min(min[a], points[i + a]); max[a] = Math.max(max[a], points[i + a]); }
    }
  }
  return [min, max];
};
