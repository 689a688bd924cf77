// ONNX Runtime (onnxruntime-node) peer for bench/peers/run.py.
//
//   node ort_peer.js --model out/online.onnx --inputs out/online --threads N
//
// Loads the model once (CPU EP, graphOptimizationLevel 'all', intraOpNumThreads N,
// interOpNumThreads 1, sequential), builds the input tensors once from the raw files
// in --inputs, prints "ready <ort version>", then serves stdin line by line:
//   run          -> one inference on the fixed input; prints the elapsed ms around
//                   session.run (in this process)
//   out PREFIX   -> one inference; writes PREFIX.<output>.f32 (raw little-endian
//                   float32) for each output; prints "ok"
//   quit         -> exits
'use strict';
const fs = require('fs');
const path = require('path');
const readline = require('readline');
const ort = require('onnxruntime-node');

function arg(name, dflt) {
  const i = process.argv.indexOf('--' + name);
  if (i < 0) {
    if (dflt === undefined) throw new Error(`missing --${name}`);
    return dflt;
  }
  return process.argv[i + 1];
}

function readRaw(file, Type) {
  const b = fs.readFileSync(file);
  const copy = new Uint8Array(b.length);
  copy.set(b);
  return new Type(copy.buffer);
}

async function main() {
  const modelPath = arg('model');
  const dir = arg('inputs');
  const threads = parseInt(arg('threads', '1'), 10);
  const meta = JSON.parse(fs.readFileSync(path.join(dir, 'meta.json'), 'utf8'));
  const feeds = {};
  if (meta.shapes.tokens) {   // clip case: tokens [N,77] int64
    feeds.tokens = new ort.Tensor('int64', readRaw(path.join(dir, 'tokens.i64'), BigInt64Array),
                                  meta.shapes.tokens);
  } else {
    feeds.imu = new ort.Tensor('float32', readRaw(path.join(dir, 'imu.f32'), Float32Array),
                               meta.shapes.imu);
  }
  if (meta.shapes.clip) {
    feeds.clip = new ort.Tensor('float32', readRaw(path.join(dir, 'clip.f32'), Float32Array),
                                meta.shapes.clip);
    feeds.group = new ort.Tensor('int64', readRaw(path.join(dir, 'group.i64'), BigInt64Array),
                                 meta.shapes.group);
    feeds.time = new ort.Tensor('float32', readRaw(path.join(dir, 'time.f32'), Float32Array),
                                meta.shapes.time);
  }
  const session = await ort.InferenceSession.create(modelPath, {
    executionProviders: ['cpu'],
    graphOptimizationLevel: 'all',
    intraOpNumThreads: threads,
    interOpNumThreads: 1,
    executionMode: 'sequential',
  });
  // Only feed what the graph declares (constant inputs may have been folded away).
  const used = {};
  for (const n of session.inputNames) used[n] = feeds[n];
  const version = require('onnxruntime-node/package.json').version;
  process.stdout.write(`ready onnxruntime-node ${version}\n`);

  const rl = readline.createInterface({input: process.stdin, terminal: false});
  for await (const line of rl) {
    const [cmd, rest] = [line.split(' ')[0], line.slice(line.indexOf(' ') + 1)];
    if (cmd === 'run') {
      const t0 = process.hrtime.bigint();
      await session.run(used);
      const t1 = process.hrtime.bigint();
      process.stdout.write(`${Number(t1 - t0) / 1e6}\n`);
    } else if (cmd === 'out') {
      const res = await session.run(used);
      for (const name of session.outputNames) {
        const d = res[name].data;
        fs.writeFileSync(`${rest}.${name}.f32`, Buffer.from(d.buffer, d.byteOffset, d.byteLength));
      }
      process.stdout.write('ok\n');
    } else if (cmd === 'quit') {
      break;
    } else {
      process.stdout.write(`error unknown command ${cmd}\n`);
    }
  }
  process.exit(0);
}

main().catch((e) => {
  process.stdout.write(`error ${String(e && e.message || e).replace(/\n/g, ' ')}\n`);
  process.exit(1);
});
