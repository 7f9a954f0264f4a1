// editor.test.mjs — the web editor in real Chromium against the real daemon: loading,
// the live preview, the layer stack, errors placed by path, undo/redo, orbit and zoom,
// the isolines toggle, and the layout at a narrow width.
import assert from 'node:assert/strict';
import { after, before } from 'node:test';
import {
  startDaemon, launchBrowser, editorTest, waitRender, seqOf, previewPixels, pixelDiff, getStyle,
  validateOnServer, dragSlider,
} from './lib/harness.mjs';

const env = {};
before(async () => {
  env.daemon = await startDaemon();
  env.browser = await launchBrowser();
});
after(async () => {
  await env.browser?.close();
  await env.daemon?.stop();
});

const lastRender = (renders) => renders.filter(Boolean).at(-1);
const layerNames = (style) => style.layers.map((l) => l.name);

editorTest(env, 'page loads with no console errors and a non-blank preview', async ({ page, consoleErrors }) => {
  await waitRender(page, 0);
  const px = await previewPixels(page);
  assert.ok(px.width >= 16 && px.height >= 16, `preview is ${px.width}x${px.height}`);
  assert.ok(px.fraction > 0.05, `only ${(px.fraction * 100).toFixed(1)}% of the preview differs from its corner`);
  assert.ok(px.colours > 8, `the preview has ${px.colours} colours`);
  await assert.doesNotReject(page.locator('#render-status').filter({ hasText: /\d+(\.\d)? ms/ }).waitFor({ timeout: 5000 }));
  await page.waitForFunction(() => document.querySelector('#preset').options.length > 1, null, { timeout: 10000 });
  // The isolines probe may be refused by a daemon without the option: the browser logs
  // that refusal, and it is the only error allowed, and only when the toggle is disabled.
  const isolinesOff = await page.locator('#isolines').isDisabled();
  const unexpected = consoleErrors.filter((e) => !(isolinesOff && /\/v1\/validate$/.test(e.url) && /status of 4\d\d/.test(e.text)));
  assert.deepEqual(unexpected, []);
});

editorTest(env, 'adding a layer and moving its fall-off slider changes the preview and the request', async ({ page, renders }) => {
  let seq = await waitRender(page, 0);
  const before = await getStyle(page);
  await page.getByRole('button', { name: '+ Layer' }).click();
  seq = await waitRender(page, seq);
  const added = await getStyle(page);
  assert.equal(added.layers.length, before.layers.length + 1);
  const li = added.layers.length - 1;
  const p0 = await previewPixels(page);
  const path = `layers[${li}].falloff`;
  const slider = page.locator(`input[type=range][data-path="${path}"]`);
  const field = page.locator(`input[type=number][data-path="${path}"]`);
  assert.equal(Number(await field.inputValue()), 90);
  const mark = renders.length;
  await dragSlider(page, slider, 0.12);
  seq = await waitRender(page, seq);
  const value = Number(await field.inputValue());
  assert.ok(value < 60, `the drag moved fall-off to ${value}`);
  assert.equal(Number(await slider.inputValue()), value);
  const sent = renders.slice(mark).filter(Boolean);
  const final = sent.at(-1);
  assert.equal(final.layers[li].falloff, value, 'the last render request carries the new fall-off');
  assert.equal((await getStyle(page)).layers[li].falloff, value);
  // While dragging the preview asks for drafts: smaller, without supersampling.
  const drafts = sent.filter((b) => b.antialias === 1 && b.width < final.width);
  assert.ok(drafts.length >= 1, `no reduced-size request among ${sent.map((b) => `${b.width}/${b.antialias}`).join(' ')}`);
  const p1 = await previewPixels(page);
  assert.ok(pixelDiff(p0, p1) > 0.5, `the preview did not change (diff ${pixelDiff(p0, p1)})`);
});

editorTest(env, 'reordering two layers and toggling one changes the render', async ({ page, renders }) => {
  let seq = await waitRender(page, 0);
  const s0 = await getStyle(page);
  assert.ok(s0.layers.length >= 3, 'the default style has a few layers');
  const p0 = await previewPixels(page);
  // Select the second layer from the bottom and move it up one place with the button.
  await page.locator('.layer-row', { hasText: s0.layers[1].name }).locator('.layer-name').click();
  await page.getByRole('button', { name: 'Move the selected layer up' }).click();
  seq = await waitRender(page, seq);
  const s1 = await getStyle(page);
  const expected = layerNames(s0);
  [expected[1], expected[2]] = [expected[2], expected[1]];
  assert.deepEqual(layerNames(s1), expected);
  assert.deepEqual(layerNames(lastRender(renders)), expected, 'the request has the new order');
  const p1 = await previewPixels(page);
  assert.ok(pixelDiff(p0, p1) > 0.5, `reordering did not change the render (diff ${pixelDiff(p0, p1)})`);

  // Drag the bottom row onto the top row (HTML drag and drop).
  const rows = page.locator('.layer-row');
  await rows.last().dragTo(rows.first(), { targetPosition: { x: 40, y: 3 } });
  seq = await waitRender(page, seq);
  const s2 = await getStyle(page);
  assert.deepEqual(layerNames(s2), [...expected.slice(1), expected[0]], 'dragging the bottom layer to the top');

  // Hide the (now) top layer: the one drawn last, over the others.
  const top = s2.layers.length - 1;
  const topName = s2.layers[top].name;
  await page.getByRole('checkbox', { name: `Show layer ${topName}` }).uncheck();
  seq = await waitRender(page, seq);
  assert.equal(lastRender(renders).layers[top].enabled, false);
  const p3 = await previewPixels(page);
  await page.getByRole('checkbox', { name: `Show layer ${topName}` }).check();
  seq = await waitRender(page, seq);
  const p4 = await previewPixels(page);
  assert.ok(pixelDiff(p3, p4) > 0.5, `toggling the layer did not change the render (diff ${pixelDiff(p3, p4)})`);
});

editorTest(env, 'an invalid value shows the server message beside that control', async ({ page }) => {
  const seq = await waitRender(page, 0);
  const s0 = await getStyle(page);
  const li = s0.layers.findIndex((l) => l.falloff > 20);
  assert.ok(li >= 0);
  if (li !== await page.evaluate(() => window.primshadeEditor.selectedLayer)) {
    await page.locator('.layer-name', { hasText: s0.layers[li].name }).click();
  }
  const path = `layers[${li}].cutoff`;
  const bad = s0.layers[li].falloff - 15; // below the fall-off: the server refuses it
  await page.locator(`input[type=number][data-path="${path}"]`).fill(String(bad));
  const control = page.locator('.ctl', { has: page.locator(`input[type=number][data-path="${path}"]`) });
  const slot = control.locator('.field-error');
  await slot.waitFor({ state: 'visible', timeout: 15000 });
  const style = structuredClone(s0);
  style.layers[li].cutoff = bad;
  const server = await validateOnServer(env.daemon, style);
  assert.equal(server.status, 422);
  assert.equal(server.body.error.path, path);
  assert.equal((await slot.textContent()).trim(), server.body.error.message);
  assert.equal(await page.locator(`input[type=number][data-path="${path}"]`).getAttribute('aria-invalid'), 'true');
  // The last good image stays.
  assert.equal(await seqOf(page), seq);
  const px = await previewPixels(page);
  assert.ok(px.fraction > 0.05, 'the preview is not blank after an error');
  // Correcting the value clears the message.
  await page.locator(`input[type=number][data-path="${path}"]`).fill(String(s0.layers[li].falloff + 5));
  await waitRender(page, seq);
  await slot.waitFor({ state: 'hidden', timeout: 5000 });
});

editorTest(env, 'undo and redo with the keyboard', async ({ page }) => {
  let seq = await waitRender(page, 0);
  const n = (await getStyle(page)).layers.length;
  await page.getByRole('button', { name: '+ Layer' }).click();
  await page.getByRole('button', { name: '+ Layer' }).click();
  assert.equal((await getStyle(page)).layers.length, n + 2);
  await page.locator('body').click({ position: { x: 5, y: 700 } }).catch(() => {});
  await page.keyboard.press('Control+z');
  assert.equal((await getStyle(page)).layers.length, n + 1);
  await page.keyboard.press('Control+z');
  assert.equal((await getStyle(page)).layers.length, n);
  await page.keyboard.press('Control+Shift+z');
  assert.equal((await getStyle(page)).layers.length, n + 1);
  seq = await waitRender(page, seq);
  assert.equal(await page.locator('.layer-row').count(), n + 1);
});

editorTest(env, 'dragging the preview orbits and the wheel zooms', async ({ page, renders }) => {
  let seq = await waitRender(page, 0);
  const p0 = await previewPixels(page);
  const box = await page.locator('#preview-box').boundingBox();
  const cx = box.x + box.width / 2, cy = box.y + box.height / 2;
  await page.mouse.move(cx, cy);
  await page.mouse.down();
  for (let i = 1; i <= 8; i++) await page.mouse.move(cx + i * 10, cy + i * 4);
  await page.mouse.up();
  seq = await waitRender(page, seq);
  const cam = (await getStyle(page)).camera;
  assert.notEqual(cam.azimuth, 0);
  assert.notEqual(cam.elevation, 0);
  assert.deepEqual(lastRender(renders).camera, cam);
  await page.mouse.wheel(0, -240);
  seq = await waitRender(page, seq);
  const zoom = (await getStyle(page)).camera.zoom;
  assert.ok(zoom > 1, `zoom is ${zoom}`);
  assert.equal(lastRender(renders).camera.zoom, zoom);
  const p1 = await previewPixels(page);
  assert.ok(pixelDiff(p0, p1) > 0.5, 'orbit and zoom changed the render');
  await page.locator('#camera-panel select').selectOption('orthographic');
  await waitRender(page, seq);
  assert.equal(lastRender(renders).camera.projection, 'orthographic');
});

editorTest(env, 'the isolines toggle follows what the daemon accepts', async ({ page, renders }) => {
  let seq = await waitRender(page, 0);
  const probe = { layers: [{ color: '#ffffff' }], isolines: { layer: 0, count: 8, color: '#000000', width: 1 } };
  const server = await validateOnServer(env.daemon, probe);
  const toggle = page.locator('#isolines');
  await page.waitForFunction(() => !document.querySelector('#isolines').disabled || document.querySelector('#isolines').title.includes('needs'), null, { timeout: 10000 });
  if (server.status === 200) {
    await toggle.check();
    seq = await waitRender(page, seq);
    const body = lastRender(renders);
    assert.equal(typeof body.isolines, 'object');
    assert.equal(body.isolines.layer, await page.evaluate(() => window.primshadeEditor.selectedLayer));
    assert.equal((await getStyle(page)).isolines, undefined, 'isolines are a view option, not part of the style');
  } else {
    assert.equal(await toggle.isDisabled(), true);
    assert.equal(await toggle.getAttribute('title'), 'needs the isolines render option');
    assert.ok(renders.every((b) => !b || b.isolines === undefined));
  }
});

editorTest(env, 'usable on a narrow window, every control has an accessible name', async ({ page }) => {
  await waitRender(page, 0);
  const overflow = await page.evaluate(() => document.documentElement.scrollWidth - window.innerWidth);
  assert.ok(overflow <= 0, `the page scrolls sideways by ${overflow}px at 400px`);
  // Every form control and custom widget has a name a screen reader can announce.
  const unnamed = await page.evaluate(() => {
    const nameOf = (el) => {
      if (el.getAttribute('aria-label')) return el.getAttribute('aria-label');
      const by = el.getAttribute('aria-labelledby');
      if (by) return by.split(/\s+/).map((id) => document.getElementById(id)?.textContent || '').join(' ');
      if (el.labels && el.labels.length) return [...el.labels].map((l) => l.textContent).join(' ');
      if (el.tagName === 'BUTTON') return el.textContent;
      return '';
    };
    return [...document.querySelectorAll('input, select, button, textarea, [tabindex="0"]')]
      .filter((el) => !el.closest('dialog:not([open])'))
      .filter((el) => !nameOf(el).trim())
      .map((el) => el.outerHTML.slice(0, 120));
  });
  assert.deepEqual(unnamed, []);
  // The main controls are reachable at this width.
  for (const name of ['+ Layer', 'Export', 'Import']) assert.ok(await page.getByRole('button', { name, exact: true }).isVisible(), `${name} is visible`);
  const px = await previewPixels(page);
  assert.ok(px.fraction > 0.05);
}, { viewport: { width: 400, height: 800 } });

editorTest(env, 'an error in an imported style opens the panel of the control it names', async ({ page }) => {
  const seq = await waitRender(page, 0);
  assert.equal(await page.locator('details', { has: page.locator('#output-panel') }).evaluate((d) => d.open), false);
  const style = { ...(await getStyle(page)), curvature: { scale: 100 } };
  const server = await validateOnServer(env.daemon, style);
  assert.equal(server.status, 422);
  assert.equal(server.body.error.path, 'curvature.scale');
  await page.locator('#import-file').setInputFiles({ name: 'bad.json', mimeType: 'application/json', buffer: Buffer.from(JSON.stringify(style)) });
  const slot = page.locator('.ctl', { has: page.locator('input[type=number][data-path="curvature.scale"]') }).locator('.field-error');
  await slot.waitFor({ state: 'visible', timeout: 15000 });
  assert.equal((await slot.textContent()).trim(), server.body.error.message);
  assert.equal(await page.locator('details', { has: page.locator('#output-panel') }).evaluate((d) => d.open), true);
  assert.match(await page.locator('#preview-error').textContent(), /curvature\.scale/);
  assert.equal(await seqOf(page), seq, 'the last good image stays');
});

editorTest(env, 'ramp stops and lights are edited and sent', async ({ page, renders }) => {
  let seq = await waitRender(page, 0);
  const li = await page.evaluate(() => window.primshadeEditor.selectedLayer);
  await page.locator('#layer-props select').filter({ hasText: 'ramp over u' }).selectOption('ramp');
  seq = await waitRender(page, seq);
  assert.equal(lastRender(renders).layers[li].ramp.length, 2);
  assert.equal(lastRender(renders).layers[li].color, undefined, 'a ramp replaces the colour');
  const bar = page.locator('.ramp-bar');
  await bar.scrollIntoViewIfNeeded();
  const bb = await bar.boundingBox();
  await page.mouse.click(bb.x + bb.width * 0.25, bb.y + 4);
  seq = await waitRender(page, seq);
  const ramp = lastRender(renders).layers[li].ramp;
  assert.equal(ramp.length, 3);
  assert.ok(ramp.every((s, i) => i === 0 || ramp[i - 1].at <= s.at), 'stops stay sorted');
  assert.ok(Math.abs(ramp[1].at - 0.25) < 0.05, `the new stop is at ${ramp[1].at}`);
  await page.getByRole('button', { name: 'Delete stop' }).click();
  seq = await waitRender(page, seq);
  assert.equal(lastRender(renders).layers[li].ramp.length, 2);

  // A second light; the layer uses it; removing the first renumbers the layer's light.
  await page.getByRole('button', { name: '+ Light' }).click();
  await page.locator(`select[data-path="layers[${li}].light"]`).selectOption('1');
  seq = await waitRender(page, seq);
  assert.equal(lastRender(renders).lights.length, 2);
  assert.equal(lastRender(renders).layers[li].light, 1);
  const g = page.locator('canvas.gizmo').nth(1);
  await g.scrollIntoViewIfNeeded();
  const gb = await g.boundingBox();
  await page.mouse.move(gb.x + gb.width / 2, gb.y + gb.height / 2);
  await page.mouse.down();
  await page.mouse.move(gb.x + gb.width * 0.85, gb.y + gb.height * 0.5, { steps: 4 });
  await page.mouse.up();
  seq = await waitRender(page, seq);
  const dir = lastRender(renders).lights[1].direction;
  assert.ok(dir[0] > 0.5 && Math.abs(dir[1]) < 0.2, `the gizmo put the light at ${dir}`);
  assert.ok(Math.abs(Math.hypot(...dir) - 1) < 0.01, 'a unit direction');
  await page.getByRole('button', { name: /^Remove light key/ }).click();
  seq = await waitRender(page, seq);
  const body = lastRender(renders);
  assert.equal(body.lights.length, 1);
  assert.equal(body.layers[li].light, 0, 'the layer follows its light to index 0');
  assert.deepEqual(body.lights[0].direction, dir);
});
