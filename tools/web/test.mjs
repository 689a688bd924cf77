// The browser half of tools/web/test.sh: Chromium (headless) loads the page, which
// streams the held-out sequence in its worker; then every pose the page holds is
// compared with the native engine's output file, and a screenshot is saved.
//   node test.mjs --url URL --chromium PATH --native POSES.safetensors --screenshot PNG \
//                 --bad-csv FILE --bad-csv-error FILE
// The bad CSV is then picked on the page, whose error must be the CLI's text for it.
// Prints the comparison per tensor, then: web_vs_native_rel=<x> window_ms=<y> screenshot=<path>
// (rel: max |web − native| / max |native| over head.out and rotmat, the worse of the two;
// window_ms: the median of the page's per-window times). Fails past 1e-5.
import fs from 'node:fs';
import puppeteer from 'puppeteer-core';

const arg = (k) => {
  const i = process.argv.indexOf('--' + k);
  if (i < 0) throw new Error(`missing --${k}`);
  return process.argv[i + 1];
};
const TOLERANCE = 1e-5;

// One F32 tensor of a safetensors file (SPEC §9 layout: 8-byte header length, JSON, data).
function tensor(path, name) {
  const b = fs.readFileSync(path);
  const n = Number(b.readBigUInt64LE(0));
  const h = JSON.parse(b.subarray(8, 8 + n).toString('utf8'));
  const t = h[name];
  if (!t || t.dtype !== 'F32') throw new Error(`${path}: no F32 tensor ${name}`);
  const [s, e] = t.data_offsets;
  const data = b.subarray(8 + n + s, 8 + n + e);
  return { shape: t.shape, data: new Float32Array(data.buffer.slice(data.byteOffset, data.byteOffset + data.length)) };
}

const browser = await puppeteer.launch({
  executablePath: arg('chromium'),
  headless: true,
  // --no-sandbox: CI runs as root, where Chromium's sandbox refuses to start. WebGL in a
  // headless machine without a GPU: SwiftShader.
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--window-size=1280,720'],
  defaultViewport: { width: 1280, height: 720 },
});
let code = 0;
try {
  const page = await browser.newPage();
  const logs = [];
  page.on('console', (m) => logs.push(`console.${m.type()}: ${m.text()}`));
  page.on('pageerror', (e) => logs.push(`pageerror: ${e.message}`));
  const t0 = Date.now();
  await page.goto(arg('url'), { waitUntil: 'load' });
  try {
    await page.waitForFunction(() => window.imutext && (window.imutext.done || window.imutext.error), {
      timeout: 180000,
      polling: 200,
    });
  } catch (e) {
    throw new Error(`the page did not finish: ${e.message}\n${logs.join('\n')}`);
  }
  const s = await page.evaluate(() => {
    const st = window.imutext;
    const b64 = (a) => {
      const u = new Uint8Array(a.buffer, a.byteOffset, a.byteLength);
      let bin = '';
      for (let i = 0; i < u.length; i += 0x8000) bin += String.fromCharCode(...u.subarray(i, i + 0x8000));
      return btoa(bin);
    };
    return st.error
      ? { error: st.error }
      : { frames: st.frames, emitted: st.emitted, isa: st.isa, windowMs: st.windowMs, head: b64(st.head), rotmat: b64(st.rotmat) };
  });
  if (s.error) throw new Error(`the page reports: ${s.error}\n${logs.join('\n')}`);
  const seconds = (Date.now() - t0) / 1000;
  const f32 = (b64) => {
    const u = Buffer.from(b64, 'base64');
    return new Float32Array(u.buffer.slice(u.byteOffset, u.byteOffset + u.length));
  };
  const native = arg('native');
  let worst = 0;
  for (const [name, web] of [['head.out', f32(s.head)], ['rotmat', f32(s.rotmat)]]) {
    const ref = tensor(native, name);
    if (ref.data.length !== web.length) throw new Error(`${name}: ${web.length} floats on the page, ${ref.data.length} native`);
    let maxAbs = 0, maxRef = 0, bad = 0;
    for (let i = 0; i < web.length; ++i) {
      if (!Number.isFinite(web[i])) ++bad;
      maxAbs = Math.max(maxAbs, Math.abs(web[i] - ref.data[i]));
      maxRef = Math.max(maxRef, Math.abs(ref.data[i]));
    }
    const rel = maxAbs / maxRef;
    console.log(`${name} [${ref.shape}]: max |web - native| ${maxAbs.toExponential(2)}, max |native| ${maxRef.toFixed(3)}, rel ${rel.toExponential(2)}${bad ? `, ${bad} not finite` : ''}`);
    worst = Math.max(worst, bad ? Infinity : rel);
  }
  const w = [...s.windowMs].sort((a, b) => a - b);
  const median = w[Math.floor(w.length / 2)];
  console.log(`page: ${s.frames} frames, ${s.emitted} poses, ${w.length} windows on ${s.isa} in ${seconds.toFixed(1)} s; ` +
    `window ms min ${w[0].toFixed(3)} median ${median.toFixed(3)} max ${w[w.length - 1].toFixed(3)}`);

  // The screenshot: paused on a standing frame of the held-out sequence ("stand still").
  await page.evaluate(() => {
    const st = window.imutext;
    st.playing = false;
    st.cursor = 1000;
  });
  await new Promise((r) => setTimeout(r, 1500));
  const shot = arg('screenshot');
  await page.screenshot({ path: shot });

  // A bad recording chosen on the page: refused with the CLI's words (test.sh ran
  // `imutext run` on the same file, by the same name, and passes its message).
  const badCsv = arg('bad-csv'), expected = fs.readFileSync(arg('bad-csv-error'), 'utf8').trim();
  await (await page.$('#input')).uploadFile(badCsv);
  await page.evaluate(() => {
    window.imutext.error = '';
    document.getElementById('tpose').value = '0';
    document.getElementById('run').click();
  });
  try {
    await page.waitForFunction(() => window.imutext.error, { timeout: 60000, polling: 100 });
  } catch (e) {
    const st = await page.evaluate(() => JSON.stringify({ files: document.getElementById("files").textContent, status: document.getElementById("status").textContent, error: document.getElementById("error").textContent }));
    throw new Error(`the page showed no error for the bad recording: ${st}\n${logs.join("\n")}`);
  }
  const shown = await page.evaluate(() => document.getElementById('error').textContent.trim());
  console.log(`bad recording: the page shows  ${shown}`);
  console.log(`               the CLI prints  ${expected}`);
  if (shown !== expected) {
    console.log('test.mjs: the page words the error differently from the CLI');
    code = 1;
  }
  if (!(worst <= TOLERANCE)) {
    console.log(`test.mjs: the page's poses differ from the native engine's by ${worst} (tolerance ${TOLERANCE})`);
    code = 1;
  }
  console.log(`web_vs_native_rel=${worst.toExponential(2)} window_ms=${median.toFixed(3)} screenshot=${shot}`);
} finally {
  await browser.close();
}
process.exit(code);
