// modelviewer_warm.mjs — model-viewer 1.12.1 kept open in one headless Chromium page (Debian's
// chromium, driven by playwright-core) and fed model after model: the warm form of
// @shopify/screenshot-glb, the fair anchor for a daemon. Each image: set the element's
// src to a new URL (a fresh path each time, so that nothing is served from the page's
// model cache), wait for its `load` event and three animation frames (as screenshot-glb
// waits; --frames N changes that), then encode the canvas as PNG (toBlob). --save PREFIX
// writes each model's last image to PREFIX-NAME.png, to check what was timed. Prints one line per model:
//   RESULT model=NAME width=W height=H runs=N median_ms=… p10_ms=… p90_ms=… first_ms=… png_bytes=…
// usage: node bench/peers/modelviewer_warm.mjs --size WxH --runs N MODEL.glb...
// env: PLAYWRIGHT_CORE (default tests/web/node_modules/playwright-core), CHROMIUM
// (default /usr/bin/chromium). The page and the models are served on 127.0.0.1 only.
import { createRequire } from 'node:module';
import fs from 'node:fs';
import http from 'node:http';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const root = path.join(here, '../..');
const require = createRequire(import.meta.url);
const { chromium } = require(process.env.PLAYWRIGHT_CORE || path.join(root, 'tests/web/node_modules/playwright-core'));
const mvPath = path.join(root, 'bench/node_modules/@google/model-viewer/dist/model-viewer.min.js');

let width = 256, height = 256, runs = 10, frames = 3, save = '';
const models = [];
for (let i = 2; i < process.argv.length; i++) {
  const a = process.argv[i];
  if (a === '--size') [width, height] = process.argv[++i].split('x').map(Number);
  else if (a === '--runs') runs = Number(process.argv[++i]);
  else if (a === '--frames') frames = Number(process.argv[++i]);
  else if (a === '--save') save = process.argv[++i];
  else models.push(path.resolve(a));
}
if (!models.length || !(width > 0) || !(height > 0) || !(runs > 0)) {
  console.error('usage: node bench/peers/modelviewer_warm.mjs --size WxH --runs N MODEL.glb...');
  process.exit(2);
}

const page_html = `<!DOCTYPE html><html><head>
<script type="module" src="/mv.js"></script>
<style>body { margin: 0 } model-viewer { --progress-bar-color: transparent; width: ${width}px; height: ${height}px }</style>
</head><body><model-viewer id="mv" interaction-prompt="none" style="background-color: transparent"></model-viewer></body></html>`;

const server = http.createServer((req, res) => {
  const url = new URL(req.url, 'http://127.0.0.1');
  if (url.pathname === '/') return res.writeHead(200, { 'Content-Type': 'text/html' }).end(page_html);
  if (url.pathname === '/mv.js') return res.writeHead(200, { 'Content-Type': 'text/javascript' }).end(fs.readFileSync(mvPath));
  const m = url.pathname.match(/^\/m\/(\d+)\/(\d+)\.glb$/);
  if (m && models[Number(m[1])]) {
    return res.writeHead(200, { 'Content-Type': 'model/gltf-binary', 'Cache-Control': 'no-store' })
      .end(fs.readFileSync(models[Number(m[1])]));
  }
  res.writeHead(404).end();
});
await new Promise((ok) => server.listen(0, '127.0.0.1', ok));
const base = `http://127.0.0.1:${server.address().port}`;

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--no-sandbox', '--disable-dev-shm-usage', '--disable-gpu'], // as screenshot-glb
});
const page = await browser.newPage({ viewport: { width, height } });
await page.goto(base + '/');
await page.waitForFunction(() => !!customElements.get('model-viewer'));

const q = (v, p) => { const s = [...v].sort((a, b) => a - b); const x = p * (s.length - 1), i = Math.floor(x); return i + 1 < s.length ? s[i] + (x - i) * (s[i + 1] - s[i]) : s[i]; };
let seq = 0;
for (let k = 0; k < models.length; k++) {
  const times = [];
  let bytes = 0, first = 0;
  for (let r = 0; r <= runs; r++) { // run 0 warms the page for this model's size
    const t = await page.evaluate(async ([src, nframes, want]) => {
      const mv = document.getElementById('mv');
      const t0 = performance.now();
      await new Promise((ok, fail) => {
        const to = setTimeout(() => fail(new Error('model-viewer did not load ' + src)), 60000);
        mv.addEventListener('load', () => { clearTimeout(to); ok(); }, { once: true });
        mv.src = src;
      });
      for (let f = 0; f < nframes; f++) await new Promise((ok) => requestAnimationFrame(ok));
      const blob = await mv.toBlob({ mimeType: 'image/png' });
      const ms = performance.now() - t0;
      let data = null;
      if (want) data = Array.from(new Uint8Array(await blob.arrayBuffer()));
      return { ms, bytes: blob.size, data };
    }, [`${base}/m/${k}/${seq++}.glb`, frames, save && r === runs]);
    if (t.data) fs.writeFileSync(`${save}-${path.basename(models[k], '.glb')}.png`, Buffer.from(t.data));
    if (r === 0) first = t.ms;
    else times.push(t.ms);
    bytes = t.bytes;
  }
  console.log(`RESULT model=${path.basename(models[k])} width=${width} height=${height} runs=${runs} ` +
    `median_ms=${q(times, 0.5).toFixed(1)} p10_ms=${q(times, 0.1).toFixed(1)} p90_ms=${q(times, 0.9).toFixed(1)} ` +
    `first_ms=${first.toFixed(1)} png_bytes=${bytes} frames=${frames}`);
}
await browser.close();
server.close();
