// The page (docs/web.md): picks the files, hands them to the worker (worker.js, the
// engine), and draws what comes back with three.js: the reconstructed 24-joint skeleton
// (the engine's forward kinematics, `imutext export`'s) beside the ground truth, in
// SPEC §7's world, which is three.js's own convention (right-handed, y up): no axis change.
//
// URL parameters (the browser test uses them): ?pace=fast streams as fast as it goes;
// ?auto=0 does not start the held-out sequence on load.
import * as THREE from 'three';
import { OrbitControls } from './three/OrbitControls.js';

const FPS = 60;
const JOINTS = 24;
const params = new URLSearchParams(location.search);
const $ = (id) => document.getElementById(id);

// What the page has (also read by tools/web/test.mjs through window.imutext).
const state = {
  frames: 0, // of the input
  emitted: 0, // poses received
  pos: null, // Float32Array [frames*24*3]
  head: null, // [frames*138]
  rotmat: null, // [frames*135]
  truth: null, // [truthFrames*24*3]
  truthFrames: 0,
  windowMs: [],
  labels: [],
  parents: [],
  cursor: 0, // the frame drawn (fractional while playing)
  playing: true,
  speed: 1,
  done: false,
  error: '',
  isa: '',
};
window.imutext = state;

// ---------------------------------------------------------------- files
const picked = { model: null, input: null, truth: null, labels: null }; // File or {name, bytes}

// A picked File (a Blob: Blob.bytes() is a method in current browsers, not the data) or
// a fetched default {name, bytes}.
async function bytesOf(f) {
  return f instanceof Blob ? await f.arrayBuffer() : f.bytes;
}

// A dropped .safetensors goes where its tensors say (the engine validates it anyway).
async function classify(file) {
  if (/\.json$/i.test(file.name)) return 'labels';
  if (/\.csv$/i.test(file.name)) return 'input';
  try {
    const head = new DataView(await file.slice(0, 8).arrayBuffer());
    const n = Number(head.getBigUint64(0, true));
    if (n > 0 && n < 1 << 24) {
      const names = Object.keys(JSON.parse(await file.slice(8, 8 + n).text()));
      if (names.includes('imu') || names.includes('imu_raw')) return 'input';
      if (names.includes('rot6d') || names.includes('rotmat')) return 'truth';
    }
  } catch (e) {
    /* not a readable safetensors header: the model slot, whose reader says why */
  }
  return picked.model ? 'input' : 'model';
}

function showFiles() {
  $('files').textContent = Object.entries(picked)
    .filter(([, f]) => f)
    .map(([k, f]) => `${k}: ${f.name}`)
    .join('\n');
  $('files').style.whiteSpace = 'pre';
}

for (const k of Object.keys(picked)) {
  $(k).addEventListener('change', (e) => {
    picked[k] = e.target.files[0] || null;
    showFiles();
  });
}
const drop = $('drop');
document.body.addEventListener('dragover', (e) => {
  e.preventDefault();
  drop.classList.add('over');
});
document.body.addEventListener('dragleave', () => drop.classList.remove('over'));
document.body.addEventListener('drop', async (e) => {
  e.preventDefault();
  drop.classList.remove('over');
  const files = [...e.dataTransfer.files];
  const slots = [];
  for (const f of files) slots.push(await classify(f));
  // a new recording comes without the last one's truth and labels, unless dropped with it
  if (slots.includes('input')) picked.truth = picked.labels = null;
  files.forEach((f, i) => (picked[slots[i]] = f));
  showFiles();
  start();
});

async function fetchFile(url) {
  const r = await fetch(url);
  if (!r.ok) throw new Error(`cannot fetch ${url}: ${r.status}`);
  return { name: url.split('/').pop(), bytes: await r.arrayBuffer() };
}

async function useDefaults() {
  $('status').textContent = 'fetching the held-out sequence…';
  picked.model = await fetchFile('data/trained_online.safetensors');
  picked.input = await fetchFile('data/imu.safetensors');
  picked.truth = await fetchFile('data/truth.safetensors');
  picked.labels = await fetchFile('data/labels.json');
  $('tpose').value = '1';
  showFiles();
}

// ---------------------------------------------------------------- worker
const worker = new Worker('worker.js');

async function start() {
  $('error').textContent = '';
  state.error = '';
  if (!picked.model || !picked.input) {
    $('error').textContent = 'pick a model and a recording';
    return;
  }
  let labels = [];
  if (picked.labels) {
    try {
      labels = JSON.parse(new TextDecoder().decode(await bytesOf(picked.labels)));
      if (!Array.isArray(labels)) throw new Error('not a list');
    } catch (e) {
      $('error').textContent = `${picked.labels.name}: not a labels file (${e.message})`;
      labels = [];
    }
  }
  const file = async (f) => (f ? { name: f.name, bytes: await bytesOf(f) } : null);
  const msg = {
    cmd: 'start',
    model: await file(picked.model),
    input: await file(picked.input),
    truth: await file(picked.truth),
    tpose: Number($('tpose').value) || 0,
    pace: $('pace').value,
    speed: state.speed,
  };
  Object.assign(state, { frames: 0, emitted: 0, pos: null, head: null, rotmat: null, truth: null });
  Object.assign(state, { truthFrames: 0, windowMs: [], labels, cursor: 0, done: false, playing: true });
  $('play').textContent = 'Pause';
  $('status').textContent = 'loading the model…';
  worker.postMessage(msg); // the bytes are copied: the picks stay usable for another run
}

worker.onmessage = (e) => {
  const m = e.data;
  if (m.type === 'error') {
    state.error = m.text;
    $('error').textContent = m.text;
    $('status').textContent = 'stopped';
  } else if (m.type === 'ready') {
    state.frames = m.frames;
    state.parents = m.parents;
    state.isa = m.isa;
    state.pos = new Float32Array(m.frames * JOINTS * 3);
    state.head = new Float32Array(m.frames * 138);
    state.rotmat = new Float32Array(m.frames * 135);
    state.truth = m.truth;
    state.truthFrames = m.truthFrames;
    buildSkeletons();
    $('scrub').max = String(Math.max(0, m.frames - 1));
    $('status').textContent = `streaming ${m.frames} frames (${m.isa}, 1 thread, hop ${m.hop})`;
  } else if (m.type === 'poses') {
    state.pos.set(m.pos, m.from * JOINTS * 3);
    state.head.set(m.head, m.from * 138);
    state.rotmat.set(m.rotmat, m.from * 135);
    state.emitted = m.to;
    state.windowMs.push(...m.windowMs);
    if (m.done) {
      state.done = true;
      $('status').textContent = `done: ${state.frames} frames, ${state.windowMs.length} windows`;
    }
  }
};

$('run').addEventListener('click', start);
$('defaults').addEventListener('click', async () => {
  await useDefaults();
  start();
});
$('play').addEventListener('click', () => {
  state.playing = !state.playing;
  $('play').textContent = state.playing ? 'Pause' : 'Play';
  worker.postMessage({ cmd: state.playing ? 'resume' : 'pause' });
});
$('scrub').addEventListener('input', (e) => {
  state.cursor = Number(e.target.value);
});
$('speed').addEventListener('change', (e) => {
  state.speed = Number(e.target.value);
  worker.postMessage({ cmd: 'speed', speed: state.speed });
});

// ---------------------------------------------------------------- 3D view
const view = $('view');
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
view.appendChild(renderer.domElement);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x1d1f24);
scene.add(new THREE.HemisphereLight(0xffffff, 0x404040, 2.5));
const grid = new THREE.GridHelper(20, 40, 0x666666, 0x3a3a3a); // the floor, y = 0
scene.add(grid);
const camera = new THREE.PerspectiveCamera(45, 1, 0.05, 100);
camera.position.set(0.6, 1.5, 4.2); // in front: the rest pose faces +z (SPEC §7)
const controls = new OrbitControls(camera, renderer.domElement);
controls.target.set(0, 0.9, 0);
controls.update();

function resize() {
  const w = view.clientWidth, h = view.clientHeight;
  renderer.setSize(w, h);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}
window.addEventListener('resize', resize);
resize();

// A skeleton: one line per bone (joint to parent) and a sphere per joint.
function makeSkeleton(color) {
  const group = new THREE.Group();
  const geo = new THREE.BufferGeometry();
  geo.setAttribute('position', new THREE.BufferAttribute(new Float32Array((JOINTS - 1) * 2 * 3), 3));
  group.add(new THREE.LineSegments(geo, new THREE.LineBasicMaterial({ color })));
  const balls = new THREE.InstancedMesh(
    new THREE.SphereGeometry(0.025, 12, 8),
    new THREE.MeshStandardMaterial({ color }),
    JOINTS,
  );
  group.add(balls);
  group.visible = false;
  scene.add(group);
  return { group, geo, balls };
}
let skeletons = null;
const SIDE = 0.5; // metres each skeleton is moved sideways from its own start

function buildSkeletons() {
  if (!skeletons) skeletons = { pred: makeSkeleton(0xff9a3c), truth: makeSkeleton(0x5ab0ff) };
  skeletons.pred.group.visible = false;
  skeletons.truth.group.visible = false;
}

const m4 = new THREE.Matrix4();
// Frame t of positions p [L*24*3], shifted so that frame 0's pelvis is at (dx, ·, 0).
function pose(s, p, t, dx) {
  const o = t * JOINTS * 3;
  const x0 = dx - p[0], z0 = -p[2];
  const at = (j, k) => p[o + j * 3 + k] + (k === 0 ? x0 : k === 2 ? z0 : 0);
  const line = s.geo.attributes.position.array;
  let i = 0;
  for (let j = 1; j < JOINTS; ++j) {
    const q = state.parents[j];
    for (const jj of [j, q]) for (let k = 0; k < 3; ++k) line[i++] = at(jj, k);
  }
  s.geo.attributes.position.needsUpdate = true;
  s.geo.computeBoundingSphere();
  for (let j = 0; j < JOINTS; ++j) s.balls.setMatrixAt(j, m4.makeTranslation(at(j, 0), at(j, 1), at(j, 2)));
  s.balls.instanceMatrix.needsUpdate = true;
  s.group.visible = true;
  return new THREE.Vector3(at(0, 0), at(0, 1), at(0, 2));
}

function currentLabel(t) {
  const now = state.labels.filter((l) => l.start <= t && t < l.end).map((l) => l.text);
  const seq = state.labels.filter((l) => l.group === 0 && l.start < 0).map((l) => l.text);
  return [...new Set([...now, ...seq])].join(' · ');
}

function median(v) {
  if (!v.length) return 0;
  const s = [...v].sort((a, b) => a - b);
  return s[Math.floor(s.length / 2)];
}

let last = performance.now();
let follow = null; // the pelvises' midpoint the camera target follows
function frame(now) {
  const dt = (now - last) / 1000;
  last = now;
  if (state.emitted > 0 && skeletons) {
    if (state.playing) state.cursor = Math.min(state.cursor + dt * FPS * state.speed, state.emitted - 1);
    state.cursor = Math.min(state.cursor, state.emitted - 1);
    const t = Math.floor(state.cursor);
    const a = pose(skeletons.pred, state.pos, t, state.truth ? SIDE : 0);
    let mid = a;
    if (state.truth && t < state.truthFrames) mid = a.clone().add(pose(skeletons.truth, state.truth, t, -SIDE)).multiplyScalar(0.5);
    mid.y = 0.9;
    if (follow) {
      const d = mid.clone().sub(follow);
      camera.position.add(d);
      controls.target.add(d);
    }
    follow = mid;
    $('scrub').value = String(t);
    $('frame').textContent = `frame ${t} / ${state.frames}  (${(t / FPS).toFixed(2)} s), ${state.emitted} reconstructed`;
    $('label').textContent = currentLabel(t);
    const w = state.windowMs;
    if (w.length)
      $('timing').textContent = `window ${w[w.length - 1].toFixed(2)} ms (median ${median(w).toFixed(2)} ms over ${w.length})`;
  }
  controls.update();
  renderer.render(scene, camera);
  requestAnimationFrame(frame);
}
requestAnimationFrame(frame);

if (params.get('pace') === 'fast') $('pace').value = 'fast';
if (params.get('auto') !== '0') useDefaults().then(start, (e) => ($('error').textContent = e.message));
