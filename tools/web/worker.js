// The page's Web Worker (docs/web.md): runs the engine (imutext_web.wasm, one thread) so
// that the page keeps drawing while windows run. Files arrive as bytes and are written
// to the engine's in-memory file system under their own names, so the library's
// readers validate them and its errors name them as the CLI would.
//
// Messages in:  {cmd: 'start', model, input, truth?, tpose, pace, speed}  (files: {name, bytes})
//               {cmd: 'pause'} {cmd: 'resume'} {cmd: 'speed', speed}
// Messages out: {type: 'ready', frames, hop, isa, parents, truth?}   truth: Float32Array [L*24*3]
//               {type: 'poses', from, to, pos, head, rotmat, windowMs, done}
//               {type: 'error', text}                                 the CLI's wording
/* global importScripts, createImutext */
importScripts('imutext_web.js');

const FPS = 60;
const JOINTS = 24;
let M = null; // the Emscripten module
let api = null;
let run = null; // the current stream: {frames, pushed, emitted, paused, speed, pace, ...}

const ready = createImutext().then((m) => {
  M = m;
  api = {
    error: m.cwrap('ie_error', 'string', []),
    isa: m.cwrap('ie_isa', 'string', []),
    modelLoad: m.cwrap('ie_model_load', 'number', ['string']),
    modelHop: m.cwrap('ie_model_hop', 'number', []),
    inputOpen: m.cwrap('ie_input_open', 'number', ['string', 'number']),
    streamStart: m.cwrap('ie_stream_start', 'number', []),
    streamPush: m.cwrap('ie_stream_push', 'number', ['number']),
    windows: m.cwrap('ie_windows', 'number', []),
    windowMs: m.cwrap('ie_window_ms', 'number', ['number']),
    headOut: m.cwrap('ie_head_out', 'number', []),
    rotmat: m.cwrap('ie_rotmat', 'number', []),
    positions: m.cwrap('ie_positions', 'number', ['number']),
    truthOpen: m.cwrap('ie_truth_open', 'number', ['string']),
    truthPositions: m.cwrap('ie_truth_positions', 'number', []),
    parent: m.cwrap('ie_joint_parent', 'number', ['number']),
  };
});

function fail(text) {
  run = null;
  postMessage({ type: 'error', text: 'imutext: error: ' + text });
}

// A file's bytes at /files/<its name>, the working directory, so that the engine's
// messages name the file as the CLI names a file given by its name.
function put(file) {
  const dir = '/files';
  if (!M.FS.analyzePath(dir).exists) M.FS.mkdir(dir);
  M.FS.chdir(dir);
  const name = file.name.replace(/[/\0]/g, '_') || 'unnamed';
  M.FS.writeFile(name, new Uint8Array(file.bytes));
  return name;
}

// Floats [from*n, to*n) of the engine's buffer at ptr, copied out of its memory.
function slice(ptr, n, from, to) {
  return M.HEAPF32.slice(ptr / 4 + from * n, ptr / 4 + to * n);
}

function start(msg) {
  run = null;
  if (!api.modelLoad(put(msg.model))) return fail(api.error());
  const frames = api.inputOpen(put(msg.input), msg.tpose);
  if (frames < 0) return fail(api.error());
  let truth = null;
  if (msg.truth) {
    const n = api.truthOpen(put(msg.truth));
    if (n < 0) return fail(api.error());
    truth = slice(api.truthPositions(), JOINTS * 3, 0, n);
  }
  if (!api.streamStart()) return fail(api.error());
  const parents = [];
  for (let j = 0; j < JOINTS; ++j) parents.push(api.parent(j));
  run = {
    id: Symbol('run'),
    frames,
    pushed: 0,
    emitted: 0,
    windowsSent: 0,
    paused: false,
    pace: msg.pace,
    speed: msg.speed || 1,
    clock0: performance.now(),
    due0: 0, // frames due at clock0 (the pace is kept across pause and speed changes)
  };
  postMessage({ type: 'ready', frames, hop: api.modelHop(), isa: api.isa(), parents, truth, truthFrames: truth ? truth.length / (JOINTS * 3) : 0 });
  step(run.id);
}

// Frames the recording's pace has made due by now.
function due(r) {
  return Math.floor(r.due0 + ((performance.now() - r.clock0) / 1000) * FPS * r.speed);
}

// One step of the stream: push what is due (realtime) or a batch (fast), send the new
// poses and window times, and schedule the next step.
function step(id) {
  const r = run;
  if (!r || r.id !== id) return;
  if (!r.paused && r.pushed < r.frames) {
    const want = r.pace === 'fast' ? r.pushed + 60 : Math.min(r.frames, due(r));
    const n = Math.min(want, r.frames) - r.pushed;
    if (n > 0) {
      const out = api.streamPush(n);
      if (out < 0) return fail(api.error());
      r.pushed += n;
      if (out > r.emitted) {
        const pos = api.positions(out);
        if (!pos) return fail(api.error());
        const nw = api.windows();
        const windowMs = [];
        for (let i = r.windowsSent; i < nw; ++i) windowMs.push(api.windowMs(i));
        r.windowsSent = nw;
        const msg = {
          type: 'poses',
          from: r.emitted,
          to: out,
          pos: slice(pos, JOINTS * 3, r.emitted, out),
          head: slice(api.headOut(), 138, r.emitted, out),
          rotmat: slice(api.rotmat(), 135, r.emitted, out),
          windowMs,
          done: out >= r.frames,
        };
        r.emitted = out;
        postMessage(msg, [msg.pos.buffer, msg.head.buffer, msg.rotmat.buffer]);
      }
    }
  }
  if (r.emitted < r.frames) setTimeout(() => step(id), r.pace === 'fast' ? 0 : 1000 / FPS);
}

onmessage = async (e) => {
  await ready;
  const msg = e.data;
  try {
    if (msg.cmd === 'start') start(msg);
    else if (run && msg.cmd === 'pause' && !run.paused) {
      run.due0 = due(run);
      run.paused = true;
    } else if (run && msg.cmd === 'resume' && run.paused) {
      run.paused = false;
      run.due0 = run.pushed;
      run.clock0 = performance.now();
    } else if (run && msg.cmd === 'speed') {
      if (!run.paused) run.due0 = due(run);
      run.clock0 = performance.now();
      run.speed = msg.speed;
    }
  } catch (err) {
    fail(String(err && err.message ? err.message : err));
  }
};
