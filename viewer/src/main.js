// The 3-D view of a regler run: the arm (every joint, flange, cabin) animated along the run,
// the desired (dashed) and actual cabin paths, a time slider, play/pause/speed, and colouring
// by ω′ or by the distance to the joint limits (the limiting joint highlighted).
//
// The page carries its data as JSON in <script id="regler-data" type="application/json">,
// written by `regler view` (crates/regler-cli/src/view.rs): the positions of every joint
// origin, the flange and the cabin point per frame, computed by regler's own forward
// kinematics from the run's joint angles, so the page does no kinematics of its own.
// Base frame, z up, metres.
//
// window.reglerView is a small hook for tests and scripts: setTime(t), time(), cabin(), joints(),
// frameCount, pixelStats().

import * as THREE from "three";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";

const data = JSON.parse(document.getElementById("regler-data").textContent);
let nFrames = data.t.length;
const nPoints = data.point_names.length; // joint origins, flange, cabin

const container = document.getElementById("view");
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
container.appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf7f7f5);
const camera = new THREE.PerspectiveCamera(40, 1, 0.05, 200);
camera.up.set(0, 0, 1);
const controls = new OrbitControls(camera, renderer.domElement);

scene.add(new THREE.HemisphereLight(0xffffff, 0x888888, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.6);
sun.position.set(4, -6, 10);
scene.add(sun);

// Floor grid in the base xy plane and the base axes (x red, y green, z blue).
const grid = new THREE.GridHelper(10, 20, 0xbbbbbb, 0xdddddd);
grid.rotation.x = Math.PI / 2;
scene.add(grid);
scene.add(new THREE.AxesHelper(1.0));

// ------------------------------------------------------------------ paths
function pathLine(points, color, dashed) {
  const g = new THREE.BufferGeometry().setFromPoints(points.map((p) => new THREE.Vector3(p[0], p[1], p[2])));
  const m = dashed
    ? new THREE.LineDashedMaterial({ color, dashSize: 0.04, gapSize: 0.03, depthTest: false })
    : new THREE.LineBasicMaterial({ color });
  const line = new THREE.Line(g, m);
  if (dashed) {
    line.computeLineDistances();
    line.renderOrder = 2; // desired on top
  }
  scene.add(line);
  return line;
}
let paths = [];
function drawPaths() {
  for (const l of paths) {
    scene.remove(l);
    l.geometry.dispose();
  }
  paths = data.actual.length > 1 ? [pathLine(data.actual, 0x1f77b4, false), pathLine(data.desired, 0x111111, true)] : [];
}
drawPaths();

// ------------------------------------------------------------------ arm
const linkMaterials = [];
const links = [];
for (let i = 0; i + 1 < nPoints; i++) {
  const mat = new THREE.MeshStandardMaterial({ color: 0xff8800, roughness: 0.6, metalness: 0.1 });
  const radius = i < 3 ? 0.09 : 0.06;
  const mesh = new THREE.Mesh(new THREE.CylinderGeometry(radius, radius, 1, 20), mat);
  scene.add(mesh);
  links.push(mesh);
  linkMaterials.push(mat);
}
const jointBalls = [];
for (let i = 0; i < nPoints - 2; i++) {
  const mesh = new THREE.Mesh(new THREE.SphereGeometry(0.11, 20, 14), new THREE.MeshStandardMaterial({ color: 0x555555 }));
  mesh.name = data.joint_names[i];
  scene.add(mesh);
  jointBalls.push(mesh);
}
const cabin = new THREE.Mesh(
  new THREE.BoxGeometry(data.cabin_size[0], data.cabin_size[1], data.cabin_size[2]),
  new THREE.MeshStandardMaterial({ color: 0x2c7fb8, transparent: true, opacity: 0.3, depthWrite: false })
);
cabin.renderOrder = 3;
scene.add(cabin);
const cabinAxes = new THREE.AxesHelper(0.5);
cabin.add(cabinAxes);

const up = new THREE.Vector3(0, 1, 0);
function place(mesh, a, b) {
  const d = new THREE.Vector3().subVectors(b, a);
  const len = d.length();
  mesh.visible = len > 1e-6;
  if (!mesh.visible) return;
  mesh.position.copy(a).addScaledVector(d, 0.5);
  mesh.quaternion.setFromUnitVectors(up, d.clone().divideScalar(len));
  mesh.scale.set(1, len, 1);
}

function point(frame, i) {
  const k = (frame * nPoints + i) * 3;
  return new THREE.Vector3(data.points[k], data.points[k + 1], data.points[k + 2]);
}

// Colour: ω′ from red (0) to green (1); limit distance per joint from red (at a limit) to green
// (range centre), the limiting joint's link drawn thicker.
function ramp(v) {
  const c = new THREE.Color();
  c.setHSL(0.33 * Math.min(1, Math.max(0, v)), 0.85, 0.45);
  return c;
}

let frame = 0;
let colourBy = "omega_prime";
const readout = document.getElementById("readout");

function show(f) {
  if (nFrames === 0) {
    readout.textContent = data.follow ? "waiting for the daemon log's first cycles …" : "the run has no samples";
    renderer.render(scene, camera);
    return;
  }
  frame = Math.min(nFrames - 1, Math.max(0, f));
  const p = [];
  for (let i = 0; i < nPoints; i++) p.push(point(frame, i));
  for (let i = 0; i + 1 < nPoints; i++) place(links[i], p[i], p[i + 1]);
  for (let i = 0; i < jointBalls.length; i++) jointBalls[i].position.copy(p[i]);
  cabin.position.copy(p[nPoints - 1]);
  const r = data.tool_rot.slice(frame * 9, frame * 9 + 9);
  const m = new THREE.Matrix4().set(r[0], r[1], r[2], 0, r[3], r[4], r[5], 0, r[6], r[7], r[8], 0, 0, 0, 0, 1);
  cabin.quaternion.setFromRotationMatrix(m);
  const w = data.omega_prime[frame];
  const lim = data.limiting[frame];
  const dist = data.limit_distance.slice(frame * data.n_joints, (frame + 1) * data.n_joints);
  // ω′: the links in its colour. Limits: each joint's ball in the colour of its distance to
  // the nearer range end, the limiting joint's ball larger (two joints may share a point).
  for (let i = 0; i < linkMaterials.length; i++) {
    linkMaterials[i].color.copy(colourBy === "omega_prime" ? ramp(w) : new THREE.Color(0xc8a070));
  }
  for (let i = 0; i < jointBalls.length; i++) {
    const limits = colourBy === "limits";
    jointBalls[i].material.color.copy(limits ? ramp(dist[i]) : new THREE.Color(0x555555));
    jointBalls[i].scale.setScalar(limits && i === lim ? 1.8 : 1.0);
    jointBalls[i].renderOrder = limits && i === lim ? 4 : 0;
  }
  slider.value = String(frame);
  const names = data.joint_names;
  readout.textContent =
    `t = ${data.t[frame].toFixed(3)} s   ω′ = ${w.toFixed(4)}   closest to a limit: ${names[lim]} ` +
    `(${(100 * dist[lim]).toFixed(1)} % of half its range left)`;
  renderer.render(scene, camera);
}

// ------------------------------------------------------------------ controls
const slider = document.getElementById("slider");
slider.max = String(Math.max(0, nFrames - 1));
slider.addEventListener("input", () => {
  if (live) live.checked = false;
  playing = false;
  playButton.textContent = "play";
  show(parseInt(slider.value, 10));
});
const playButton = document.getElementById("play");
let playing = false;
playButton.addEventListener("click", () => {
  playing = !playing;
  playButton.textContent = playing ? "pause" : "play";
  if (playing && frame >= nFrames - 1) show(0);
  last = performance.now();
});
const speed = document.getElementById("speed");
document.getElementById("colour").addEventListener("change", (e) => {
  colourBy = e.target.value;
  show(frame);
});

// Camera: look at the middle of the run from the side and above, far enough to see it all.
let fitted = false;
function fitCamera() {
  if (fitted || data.points.length === 0) return;
  fitted = true;
  const box = new THREE.Box3();
  for (let i = 0; i < data.points.length; i += 3) box.expandByPoint(new THREE.Vector3(data.points[i], data.points[i + 1], data.points[i + 2]));
  const centre = box.getCenter(new THREE.Vector3());
  const size = Math.max(1.5, box.getSize(new THREE.Vector3()).length());
  camera.position.set(centre.x + 0.9 * size, centre.y - 1.3 * size, centre.z + 0.6 * size);
  controls.target.copy(centre);
  controls.update();
}
camera.position.set(6, -8, 5);
fitCamera();
controls.addEventListener("change", () => renderer.render(scene, camera));

// Follow mode: ask the server for the frames after the last one, append them, and (when
// "live" is ticked) show the newest.
const live = document.getElementById("live");
if (data.follow) {
  document.getElementById("live-label").style.display = "";
  const poll = () =>
    fetch(`/frames?from=${nFrames}`, { cache: "no-store" })
      .then((r) => r.json())
      .then((c) => {
        if (c.from !== nFrames || c.t.length === 0) return;
        for (const k of ["t", "points", "tool_rot", "omega_prime", "limit_distance", "limiting", "desired", "actual"]) data[k].push(...c[k]);
        nFrames = data.t.length;
        slider.max = String(nFrames - 1);
        drawPaths();
        fitCamera();
        if (live.checked || nFrames === c.t.length) show(nFrames - 1);
      })
      .catch(() => {})
      .finally(() => setTimeout(poll, 200));
  poll();
}

function resize() {
  const w = container.clientWidth - 2;
  const h = Math.max(300, window.innerHeight - container.getBoundingClientRect().top - 20);
  renderer.setSize(w, h);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  renderer.render(scene, camera);
}
window.addEventListener("resize", resize);

let last = performance.now();
let clock = 0; // run time shown while playing (s)
function tick(now) {
  if (playing) {
    clock = data.t[frame] + ((now - last) / 1000) * parseFloat(speed.value);
    let f = frame;
    while (f + 1 < nFrames && data.t[f + 1] <= clock) f++;
    if (f >= nFrames - 1) {
      playing = false;
      playButton.textContent = "play";
    }
    if (f !== frame) show(f);
  }
  last = now;
  requestAnimationFrame(tick);
}

// ------------------------------------------------------------------ hook
function frameAt(t) {
  let best = 0;
  for (let i = 0; i < nFrames; i++) if (Math.abs(data.t[i] - t) < Math.abs(data.t[best] - t)) best = i;
  return best;
}
window.reglerView = {
  get frameCount() {
    return nFrames;
  },
  setTime(t) {
    show(frameAt(t));
    return data.t[frame];
  },
  time() {
    return data.t[frame];
  },
  // The joint balls drawn, by their joint's name.
  joints() {
    return jointBalls.map((m) => m.name);
  },
  // The cabin point as drawn (m, base frame).
  cabin() {
    return [cabin.position.x, cabin.position.y, cabin.position.z];
  },
  // Distinct colours in a 64 × 64 sample of the canvas (1: blank).
  pixelStats() {
    renderer.render(scene, camera);
    const c = document.createElement("canvas");
    c.width = 64;
    c.height = 64;
    const g = c.getContext("2d");
    g.drawImage(renderer.domElement, 0, 0, 64, 64);
    const px = g.getImageData(0, 0, 64, 64).data;
    const seen = new Set();
    for (let i = 0; i < px.length; i += 4) seen.add((px[i] << 16) | (px[i + 1] << 8) | px[i + 2]);
    return seen.size;
  },
};

resize();
show(0);
requestAnimationFrame(tick);
document.body.dataset.ready = "1";
