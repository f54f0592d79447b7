// The 3D replay of one ffm flight (python -m ffm.logtools replay): bundled with three.js by esbuild into the
// one HTML file, with the flight's data as JSON in <script id="ffm-data">. Nothing is fetched at view time.
// The robot model is not here: every frame's link poses come computed from the URDF (logtools/robot.py);
// this only places meshes, draws the curves and keeps the cursor on the slider.
import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

const D = JSON.parse(document.getElementById("ffm-data").textContent);
const N = D.frames.t.length;
const NF = D.robot.frames.length;

// --- 3D -----------------------------------------------------------------------------------------------------
const view = document.getElementById("view");
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
view.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf4f5f7);
THREE.Object3D.DEFAULT_UP.set(0, 0, 1);
const camera = new THREE.PerspectiveCamera(45, 1, 0.01, 100);
camera.up.set(0, 0, 1);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8090a0, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(3, -4, 6);
scene.add(sun);

const grid = new THREE.GridHelper(6, 12, 0xb0b4ba, 0xd6d9de);
grid.rotation.x = Math.PI / 2;
scene.add(grid);
scene.add(new THREE.AxesHelper(0.5));

const mat = (c, o = 1) => new THREE.MeshStandardMaterial({ color: c, transparent: o < 1, opacity: o, roughness: 0.6 });
const frames = D.robot.frames.map(() => { const g = new THREE.Group(); g.matrixAutoUpdate = false; scene.add(g); return g; });
const frameIndex = Object.fromEntries(D.robot.frames.map((n, i) => [n, i]));

const bb = D.robot.base_box;
const base = new THREE.Mesh(new THREE.BoxGeometry(bb[0], bb[1], bb[2]), mat(0xbfb89a));
frames[0].add(base);
for (const c of D.robot.capsules) {
  // three's capsule runs along its y axis: turned onto the capsule's z, then placed as the URDF says
  const g = new THREE.CapsuleGeometry(c.radius, c.length, 6, 16).rotateX(Math.PI / 2);
  const m = new THREE.Mesh(g, mat(0x2a6bc7));
  m.position.set(...c.center);
  m.quaternion.set(c.quat[1], c.quat[2], c.quat[3], c.quat[0]);
  frames[frameIndex[c.link]].add(m);
}
const tool = new THREE.AxesHelper(0.25);
frames[frameIndex[D.robot.tool]].add(tool);

const target = new THREE.Group();
target.add(new THREE.Mesh(new THREE.SphereGeometry(D.meta.target_radius, 24, 16), mat(0xd62728, 0.6)));
target.add(new THREE.Mesh(new THREE.SphereGeometry(D.meta.d0, 32, 20), mat(0xd62728, 0.1)));
target.add(new THREE.AxesHelper(0.35));
scene.add(target);
const obstacle = new THREE.Mesh(new THREE.SphereGeometry(D.meta.obstacle_radius, 24, 16), mat(0x333333, 0.9));
scene.add(obstacle);

const trailGeom = new THREE.BufferGeometry();
trailGeom.setAttribute("position", new THREE.BufferAttribute(new Float32Array(D.frames.ee), 3));
const trail = new THREE.Line(trailGeom, new THREE.LineBasicMaterial({ color: 0x1a9e3a }));
trail.frustumCulled = false;
scene.add(trail);

const controls = new OrbitControls(camera, renderer.domElement);
{
  const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
  const grow = (x, y, z) => { [x, y, z].forEach((v, k) => { lo[k] = Math.min(lo[k], v); hi[k] = Math.max(hi[k], v); }); };
  for (let i = 0; i < N; i++) { const e = D.frames.ee, b = D.frames.pose; grow(e[3 * i], e[3 * i + 1], e[3 * i + 2]); grow(b[i * NF * 7], b[i * NF * 7 + 1], b[i * NF * 7 + 2]); }
  grow(...D.frames.target.slice(0, 3)); grow(...D.frames.obstacle.slice(0, 3));
  const c = lo.map((v, k) => (v + hi[k]) / 2), r = Math.max(1.0, ...hi.map((v, k) => v - lo[k]));
  controls.target.set(...c);
  camera.position.set(c[0] + 1.0 * r, c[1] - 1.5 * r, c[2] + 0.7 * r);
  controls.update();
}

const tmpM = new THREE.Matrix4(), tmpQ = new THREE.Quaternion(), tmpP = new THREE.Vector3(), ONE = new THREE.Vector3(1, 1, 1);
function place(i) {
  const p = D.frames.pose;
  for (let k = 0; k < NF; k++) {
    const o = (i * NF + k) * 7;
    tmpP.set(p[o], p[o + 1], p[o + 2]);
    tmpQ.set(p[o + 4], p[o + 5], p[o + 6], p[o + 3]);
    frames[k].matrix.compose(tmpP, tmpQ, ONE);
    frames[k].matrixWorldNeedsUpdate = true;
  }
  const t = D.frames.target, o = D.frames.obstacle;
  target.position.set(t[7 * i], t[7 * i + 1], t[7 * i + 2]);
  target.quaternion.set(t[7 * i + 4], t[7 * i + 5], t[7 * i + 6], t[7 * i + 3]);
  obstacle.position.set(o[3 * i], o[3 * i + 1], o[3 * i + 2]);
  trailGeom.setDrawRange(0, i + 1);
}

// --- curves -------------------------------------------------------------------------------------------------
const tMin = D.frames.t[0], tMax = Math.max(D.frames.t[N - 1], tMin + 1e-6);
const panels = [
  { id: "plot-d", title: "d (m)", series: [{ t: D.curves.t, y: D.curves.d, c: "#1f77b4" }], limit: D.meta.d0 },
  { id: "plot-theta", title: "theta (deg)", series: [{ t: D.curves.t, y: D.curves.theta, c: "#ff7f0e" }], limit: D.meta.theta0 },
  { id: "plot-torque", title: "torque (Nm)", series: D.curves.torque.map((y, k) => ({ t: D.curves.t_cmd, y, c: ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"][k], name: `u${k + 1}` })) },
];
const PAD = { l: 46, r: 8, t: 14, b: 16 };
function drawPanel(P) {
  const cv = document.getElementById(P.id), dpr = window.devicePixelRatio || 1;
  const w = cv.clientWidth, h = cv.clientHeight;
  cv.width = Math.round(w * dpr); cv.height = Math.round(h * dpr);
  const bg = document.createElement("canvas"); bg.width = cv.width; bg.height = cv.height;
  const g = bg.getContext("2d"); g.scale(dpr, dpr);
  let lo = Infinity, hi = -Infinity;
  for (const s of P.series) for (const v of s.y) if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  if (P.limit !== undefined) { lo = Math.min(lo, 0); hi = Math.max(hi, P.limit); }
  if (!(hi > lo)) { lo -= 1; hi += 1; }
  const X = (t) => PAD.l + (t - tMin) / (tMax - tMin) * (w - PAD.l - PAD.r);
  const Y = (v) => h - PAD.b - (v - lo) / (hi - lo) * (h - PAD.t - PAD.b);
  g.fillStyle = "#fff"; g.fillRect(0, 0, w, h);
  g.fillStyle = "rgba(255,160,0,0.18)";
  for (const [a, b] of D.meta.safe) g.fillRect(X(a), PAD.t, Math.max(1, X(b) - X(a)), h - PAD.t - PAD.b);
  g.strokeStyle = "#ccc"; g.strokeRect(PAD.l, PAD.t, w - PAD.l - PAD.r, h - PAD.t - PAD.b);
  g.fillStyle = "#333"; g.font = "11px sans-serif";
  g.fillText(P.title, PAD.l + 4, PAD.t - 3);
  g.fillText(hi.toPrecision(3), 2, PAD.t + 8); g.fillText(lo.toPrecision(3), 2, h - PAD.b);
  if (P.limit !== undefined) { g.strokeStyle = "#999"; g.setLineDash([4, 3]); g.beginPath(); g.moveTo(PAD.l, Y(P.limit)); g.lineTo(w - PAD.r, Y(P.limit)); g.stroke(); g.setLineDash([]); }
  if (D.meta.capture_t !== null) { g.strokeStyle = "#2ca02c"; g.beginPath(); g.moveTo(X(D.meta.capture_t), PAD.t); g.lineTo(X(D.meta.capture_t), h - PAD.b); g.stroke(); }
  for (const s of P.series) {
    g.strokeStyle = s.c; g.lineWidth = 1.2; g.beginPath();
    let pen = false;
    for (let i = 0; i < s.t.length; i++) {
      const v = s.y[i];
      if (v === null || s.t[i] === null) { pen = false; continue; }
      if (pen) g.lineTo(X(s.t[i]), Y(v)); else g.moveTo(X(s.t[i]), Y(v));
      pen = true;
    }
    g.stroke();
  }
  P.bg = bg; P.X = X; P.cv = cv; P.dpr = dpr; P.h = h;
}
function cursor(t) {
  for (const P of panels) {
    const g = P.cv.getContext("2d");
    g.setTransform(1, 0, 0, 1, 0, 0); g.drawImage(P.bg, 0, 0); g.scale(P.dpr, P.dpr);
    g.strokeStyle = "#000"; g.lineWidth = 1; g.beginPath(); g.moveTo(P.X(t), PAD.t); g.lineTo(P.X(t), P.h - PAD.b); g.stroke();
  }
}

// --- time ---------------------------------------------------------------------------------------------------
const slider = document.getElementById("slider"), label = document.getElementById("time");
const playBtn = document.getElementById("play"), speedSel = document.getElementById("speed");
slider.max = String(N - 1);
let frame = 0, playing = false, simT = tMin, lastWall = null;
function show(i) {
  frame = Math.max(0, Math.min(N - 1, i | 0));
  place(frame);
  const t = D.frames.t[frame];
  slider.value = String(frame);
  label.textContent = `t = ${t.toFixed(2)} s  (frame ${frame + 1} of ${N}${D.meta.stride > 1 ? `, every ${D.meta.stride}th state` : ""})`;
  cursor(t);
  renderer.render(scene, camera);
}
function frameAt(t) { let a = 0, b = N - 1; while (a < b) { const m = (a + b + 1) >> 1; if (D.frames.t[m] <= t) a = m; else b = m - 1; } return a; }
slider.addEventListener("input", () => { playing = false; playBtn.textContent = "play"; simT = D.frames.t[+slider.value]; show(+slider.value); });
playBtn.addEventListener("click", () => {
  playing = !playing; playBtn.textContent = playing ? "pause" : "play"; lastWall = null;
  if (playing && frame >= N - 1) simT = tMin;
});
function tick(now) {
  if (playing) {
    if (lastWall !== null) simT += (now - lastWall) / 1000 * Number(speedSel.value);
    lastWall = now;
    if (simT >= tMax) { simT = tMax; playing = false; playBtn.textContent = "play"; }
    const i = frameAt(simT);
    if (i !== frame) show(i);
  }
  requestAnimationFrame(tick);
}
controls.addEventListener("change", () => renderer.render(scene, camera));
function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h, false);
  renderer.domElement.style.width = "100%"; renderer.domElement.style.height = "100%";
  camera.aspect = w / Math.max(1, h); camera.updateProjectionMatrix();
  panels.forEach(drawPanel);
  show(frame);
}
window.addEventListener("resize", resize);
document.getElementById("title").textContent = D.meta.title;
document.getElementById("facts").textContent = D.meta.facts;
resize();
requestAnimationFrame(tick);
window.ffmReplay = { frames: N, show, get frame() { return frame; }, ready: true };
document.body.dataset.ready = "1";
