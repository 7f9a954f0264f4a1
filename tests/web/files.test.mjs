// files.test.mjs — the editor's ways in and out, in real Chromium against the real daemon:
// mesh upload (file picker and drag-and-drop), presets, export/import, the URL fragment
// and local storage, copy as curl, download at a chosen size.
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import { mkdtempSync, readFileSync, rmSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import path from 'node:path';
import { after, before } from 'node:test';
import { startDaemon, launchBrowser, editorTest, openEditor, waitRender, previewPixels, getStyle } from './lib/harness.mjs';

const env = {};
let tmp;
before(async () => {
  tmp = mkdtempSync(path.join(tmpdir(), 'primshade-webfiles-'));
  env.daemon = await startDaemon();
  env.browser = await launchBrowser();
});
after(async () => {
  await env.browser?.close();
  await env.daemon?.stop();
  if (tmp) rmSync(tmp, { recursive: true, force: true });
});

const lastRender = (renders) => renders.filter(Boolean).at(-1);

// An octahedron: 6 vertices, 8 triangles.
const OCTAHEDRON = `# octahedron
v 1 0 0
v -1 0 0
v 0 1 0
v 0 -1 0
v 0 0 1
v 0 0 -1
f 1 3 5
f 3 2 5
f 2 4 5
f 4 1 5
f 3 1 6
f 2 3 6
f 4 2 6
f 1 4 6
`;

async function readDownload(download) {
  const file = path.join(tmp, `${Date.now()}-${download.suggestedFilename()}`);
  await download.saveAs(file);
  return { file, bytes: readFileSync(file) };
}

editorTest(env, 'uploading a mesh file makes it the current mesh', async ({ page, renders }) => {
  let seq = await waitRender(page, 0);
  const objPath = path.join(tmp, 'octahedron.obj');
  writeFileSync(objPath, OCTAHEDRON);
  await page.locator('#mesh-file').setInputFiles(objPath);
  await page.waitForFunction(() => document.querySelector('select[data-path="mesh"]').value.startsWith('sha256:'), null, { timeout: 20000 });
  const id = await page.locator('select[data-path="mesh"]').inputValue();
  assert.match(id, /^sha256:[0-9a-f]{64}$/);
  assert.equal((await getStyle(page)).mesh, id);
  await page.locator('#mesh-info').filter({ hasText: /\b8 triangles\b/ }).waitFor({ timeout: 5000 });
  seq = await waitRender(page, seq);
  assert.equal(lastRender(renders).mesh, id, 'the preview renders the upload');
  const px = await previewPixels(page);
  assert.ok(px.fraction > 0.02, 'the octahedron is visible');
  const listed = await (await fetch(`${env.daemon.url}/v1/meshes`)).text();
  assert.ok(listed.includes(id), 'the daemon lists the upload');

  // Drag-and-drop of a file onto the page uploads it too.
  const box = readFileSync(path.join(process.env.PS_ASSIMP_MODELS || '/usr/share/assimp/models', 'OBJ', 'box.obj'), 'latin1');
  await page.evaluate((text) => {
    const dt = new DataTransfer();
    dt.items.add(new File([text], 'box.obj', { type: 'model/obj' }));
    const target = document.querySelector('#preview-box');
    for (const type of ['dragenter', 'dragover', 'drop']) target.dispatchEvent(new DragEvent(type, { dataTransfer: dt, bubbles: true, cancelable: true }));
  }, box);
  await page.waitForFunction((prev) => {
    const v = document.querySelector('select[data-path="mesh"]').value;
    return v.startsWith('sha256:') && v !== prev;
  }, id, { timeout: 20000 });
  const id2 = (await getStyle(page)).mesh;
  assert.notEqual(id2, id);
  await waitRender(page, seq);
  assert.equal(lastRender(renders).mesh, id2);
  assert.equal(await page.locator('#drop-overlay').isHidden(), true);
});

editorTest(env, 'a preset loads', async ({ page, renders }) => {
  let seq = await waitRender(page, 0);
  const list = await (await fetch(`${env.daemon.url}/v1/presets`)).json();
  const names = (Array.isArray(list) ? list : list.presets).map((p) => (typeof p === 'string' ? p : p.name));
  assert.ok(names.length >= 1, 'the daemon has presets');
  const name = names.includes('cartoon') ? 'cartoon' : names[0];
  const preset = await (await fetch(`${env.daemon.url}/v1/presets/${name}`)).json();
  const doc = preset.layers ? preset : preset.style;
  await page.waitForFunction((n) => [...document.querySelector('#preset').options].some((o) => o.value === n), name, { timeout: 10000 });
  await page.locator('#preset').selectOption(name);
  seq = await waitRender(page, seq);
  const style = await getStyle(page);
  assert.deepEqual(style.layers.map((l) => l.name), (doc.layers || []).map((l) => l.name));
  assert.equal(style.mesh, doc.mesh || 'builtin:sphere');
  assert.equal(lastRender(renders).mesh, style.mesh);
  assert.deepEqual(lastRender(renders).layers.map((l) => l.extent), (doc.layers || []).map((l) => l.extent ?? 0));
  assert.equal(await page.locator('.layer-row').count(), doc.layers.length);
  // Undo brings the previous style back.
  await page.getByRole('button', { name: '↶ Undo' }).click();
  assert.notDeepEqual((await getStyle(page)).layers.map((l) => l.name), style.layers.map((l) => l.name));
});

editorTest(env, 'export then import gives the same style, and the URL reopens it', async ({ page, context }) => {
  let seq = await waitRender(page, 0);
  // A few edits so that the style is not the default.
  const name = page.locator('#layer-props input[type=text][data-path$=".name"]');
  await name.fill('rim light');
  const li = await page.evaluate(() => window.primshadeEditor.selectedLayer);
  await page.locator(`input[type=number][data-path="layers[${li}].extent"]`).fill('33');
  await page.locator('select[data-path="mesh"]').selectOption('builtin:torus');
  seq = await waitRender(page, seq);
  const edited = await getStyle(page);
  assert.equal(edited.layers[li].name, 'rim light');
  assert.equal(edited.layers[li].extent, 33);

  const [download] = await Promise.all([page.waitForEvent('download'), page.getByRole('button', { name: 'Export', exact: true }).click()]);
  const exported = await readDownload(download);
  assert.deepEqual(JSON.parse(exported.bytes), edited);

  await page.getByRole('button', { name: '+ Layer' }).click();
  assert.notDeepEqual(await getStyle(page), edited);
  await page.locator('#import-file').setInputFiles(exported.file);
  await page.waitForFunction((n) => window.primshadeEditor.getStyle().layers.length === n, edited.layers.length, { timeout: 5000 });
  assert.deepEqual(await getStyle(page), edited);
  const [again] = await Promise.all([page.waitForEvent('download'), page.getByRole('button', { name: 'Export', exact: true }).click()]);
  assert.equal((await readDownload(again)).bytes.toString(), exported.bytes.toString(), 'a second export is byte-identical');
  seq = await waitRender(page, seq);

  // The fragment carries the style: a fresh browser context (no storage) reopens it.
  await page.waitForFunction(() => location.hash.startsWith('#style='), null, { timeout: 5000 });
  await page.waitForTimeout(400); // the fragment is written 250 ms after the last edit
  const link = page.url();
  const other = await openEditor(env.browser, env.daemon, { urlOverride: link });
  try {
    await waitRender(other.page, 0);
    assert.deepEqual(await getStyle(other.page), edited, 'the link reopens the style');
    assert.equal(lastRender(other.renders).mesh, 'builtin:torus');
  } finally {
    await other.context.close();
  }
  // Local storage keeps it across a reload without the fragment.
  const bare = await context.newPage();
  await bare.goto(`${env.daemon.url}/?preview=192`);
  await waitRender(bare, 0);
  assert.deepEqual(await getStyle(bare), edited, 'local storage keeps the style');
});

editorTest(env, 'copy as curl gives a command that renders the style', async ({ page }) => {
  await waitRender(page, 0);
  await page.getByRole('button', { name: 'Copy as curl' }).click();
  await page.waitForFunction(() => document.querySelector('#curl-text').value.length > 0);
  const cmd = await page.evaluate(() => navigator.clipboard.readText());
  assert.equal(cmd, await page.locator('#curl-text').inputValue());
  assert.match(cmd, /^curl .*\/v1\/render/);
  const out = path.join(tmp, 'curl');
  rmSync(out, { recursive: true, force: true });
  execFileSync('mkdir', ['-p', out]);
  execFileSync('/bin/sh', ['-c', cmd], { cwd: out, timeout: 60000 });
  const png = readFileSync(path.join(out, 'render.png'));
  assert.equal(png.subarray(1, 4).toString(), 'PNG');
  const style = await getStyle(page);
  assert.equal(png.readUInt32BE(16), style.width);
  assert.equal(png.readUInt32BE(20), style.height);
}, { permissions: ['clipboard-read', 'clipboard-write'] });

editorTest(env, 'download renders at the chosen size', async ({ page }) => {
  await waitRender(page, 0);
  await page.getByRole('button', { name: 'Download…' }).click();
  await page.getByLabel('Width (px)').fill('96');
  await page.getByLabel('Height (px)').fill('64');
  const [download] = await Promise.all([page.waitForEvent('download'), page.getByRole('button', { name: 'Render and download' }).click()]);
  const { bytes } = await readDownload(download);
  assert.equal(bytes.subarray(1, 4).toString(), 'PNG');
  assert.equal(bytes.readUInt32BE(16), 96);
  assert.equal(bytes.readUInt32BE(20), 64);
  assert.equal(await page.locator('#download-dialog').evaluate((d) => d.open), false);
});

editorTest(env, 'a keyframed preset shows its variations, and one turns back into a constant', async ({ page, renders }) => {
  let seq = await waitRender(page, 0);
  await page.waitForFunction(() => [...document.querySelector('#preset').options].some((o) => o.value === 'impact'), null, { timeout: 10000 });
  await page.locator('#preset').selectOption('impact');
  seq = await waitRender(page, seq);
  // layer 1's enhancement is keyframed (presets/impact.json)
  await page.locator('.layer-row[data-index="1"]').click();
  const chip = page.locator('.vary[data-path="layers[1].enhancement"]');
  await chip.waitFor({ state: 'visible', timeout: 5000 });
  assert.match(await chip.textContent(), /keyframed \(\d+ keys?/);
  assert.equal(await page.locator('input[type=number][data-path="layers[1].enhancement"]').isDisabled(), true);
  // the render request carried the variation as it is
  assert.equal(typeof lastRender(renders).layers[1].enhancement, 'object');
  await chip.getByRole('button').click();
  seq = await waitRender(page, seq);
  const v = (await getStyle(page)).layers[1].enhancement;
  assert.equal(typeof v, 'number');
  assert.equal(lastRender(renders).layers[1].enhancement, v);
  assert.equal(await chip.isHidden(), true);
  assert.equal(await page.locator('input[type=number][data-path="layers[1].enhancement"]').isDisabled(), false);
});
