// ramp.js — the colour ramp editor of one layer: K(u) over u/π in [0, 1].
//
// A gradient bar with one handle per stop. Click the bar to add a stop (its colour is the
// ramp's colour there), drag a handle (or focus it and use the arrow keys) to move it,
// Delete to remove it; the selected stop's position and colour have fields below. Stops
// are kept sorted by position in the document (the style requires it) and the selection
// follows the stop being moved. Does NOT: switch a layer between colour and ramp
// (layers.js does).

import { h, uid, registerErrorSlot } from './controls.js';
import { sampleRamp, splitColor, joinColor, cssColor, round } from './doc.js';

const selected = new Map(); // layer index -> selected stop index (survives panel rebuilds)

export function rampEditor(ctx, li) {
  const path = `layers[${li}].ramp`;
  const bar = h('div', { class: 'ramp-bar', role: 'group', 'aria-label': 'Colour ramp over u, from u = 0 (left) to u = π (right); click to add a stop' });
  const handles = h('div', { class: 'ramp-handles' });
  bar.append(handles);
  const atId = uid('at');
  const at = h('input', { type: 'number', id: atId, min: 0, max: 1, step: 0.01, 'aria-label': 'Selected stop position (u/π, 0 to 1)' });
  const pick = h('input', { type: 'color', 'aria-label': 'Selected stop colour' });
  const alpha = h('input', { type: 'number', min: 0, max: 1, step: 0.01, class: 'alpha', 'aria-label': 'Selected stop alpha' });
  const del = h('button', { type: 'button', class: 'small', title: 'Delete the selected stop (Delete key on a handle)' }, 'Delete stop');
  const add = h('button', { type: 'button', class: 'small', title: 'Add a stop in the widest gap' }, 'Add stop');
  let ramp = [];
  const sel = () => Math.min(selected.get(li) ?? 0, Math.max(0, ramp.length - 1));

  // Applies f to a copy of the ramp, re-sorts it, and keeps the selection on stop k.
  const change = (f, k, opts = {}) => {
    ctx.set(path, null, {
      ...opts,
      mutate: (doc) => {
        const r = doc.layers[li].ramp.map((s) => ({ ...s }));
        const keep = f(r, k);
        const order = r.map((s, i) => i).sort((a, b) => r[a].at - r[b].at || a - b);
        doc.layers[li].ramp = order.map((i) => r[i]);
        selected.set(li, Math.max(0, order.indexOf(keep)));
      },
    });
  };

  const posOf = (ev) => {
    const r = bar.getBoundingClientRect();
    return Math.min(1, Math.max(0, (ev.clientX - r.left) / Math.max(1, r.width)));
  };

  bar.addEventListener('pointerdown', (ev) => {
    if (ev.target !== bar && ev.target !== handles) return;
    const t = round(posOf(ev), 3);
    change((r) => { r.push({ at: t, color: sampleRamp(r, t) }); return r.length - 1; }, 0);
    ctx.release();
  });

  function renderHandles() {
    const stops = [...ramp];
    bar.style.background = stops.length === 1 ? cssColor(stops[0].color)
      : `linear-gradient(90deg, ${stops.map((s) => `${cssColor(s.color)} ${(s.at * 100).toFixed(2)}%`).join(', ')})`;
    while (handles.children.length > stops.length) handles.lastChild.remove();
    while (handles.children.length < stops.length) handles.append(makeHandle(handles.children.length));
    stops.forEach((s, k) => {
      const b = handles.children[k];
      b.style.left = `${(s.at * 100).toFixed(2)}%`;
      b.style.setProperty('--stop', cssColor(s.color));
      b.setAttribute('aria-label', `Stop ${k + 1} of ${stops.length}: at ${s.at}, colour ${s.color}`);
      b.setAttribute('aria-pressed', String(k === sel()));
    });
    const s = stops[sel()];
    if (s) {
      if (document.activeElement !== at) at.value = String(s.at);
      pick.value = splitColor(s.color).hex;
      if (document.activeElement !== alpha) alpha.value = String(round(splitColor(s.color).alpha, 3));
    }
    del.disabled = stops.length <= 1;
  }

  function makeHandle(k) {
    const b = h('button', { type: 'button', class: 'ramp-handle', title: 'Drag to move; Delete removes; arrows nudge' });
    let drag = null;
    b.addEventListener('pointerdown', (ev) => {
      ev.stopPropagation();
      const idx = [...handles.children].indexOf(b);
      selected.set(li, idx);
      drag = { gesture: `${path}#drag${uid('g')}`, moved: false };
      b.setPointerCapture(ev.pointerId);
      renderHandles();
    });
    b.addEventListener('pointermove', (ev) => {
      if (!drag) return;
      drag.moved = true;
      const t = round(posOf(ev), 3);
      change((r, i) => { r[i].at = t; return i; }, sel(), { gesture: drag.gesture, draft: true });
      // After re-sorting, the selected stop may have another handle; keep the capture on
      // the handle under the pointer by re-rendering positions only.
    });
    const end = () => { if (drag) { drag = null; ctx.release(); } };
    b.addEventListener('pointerup', end);
    b.addEventListener('lostpointercapture', end);
    b.addEventListener('click', () => { selected.set(li, [...handles.children].indexOf(b)); renderHandles(); });
    b.addEventListener('keydown', (ev) => {
      const i = [...handles.children].indexOf(b);
      if (ev.key === 'Delete' || ev.key === 'Backspace') {
        ev.preventDefault();
        if (ramp.length > 1) { change((r, j) => { r.splice(j, 1); return Math.max(0, j - 1); }, i); ctx.release(); }
      } else if (ev.key === 'ArrowLeft' || ev.key === 'ArrowRight') {
        ev.preventDefault();
        const d = (ev.key === 'ArrowLeft' ? -1 : 1) * (ev.shiftKey ? 0.1 : 0.01);
        change((r, j) => { r[j].at = round(Math.min(1, Math.max(0, r[j].at + d)), 3); return j; }, i, { gesture: `${path}#key` });
        ctx.release();
        handles.children[sel()]?.focus();
      }
    });
    void k;
    return b;
  }

  at.addEventListener('input', () => {
    const v = Number(at.value);
    if (at.value.trim() === '' || !Number.isFinite(v)) return;
    change((r, i) => { r[i].at = v; return i; }, sel(), { gesture: `${path}#at` });
  });
  at.addEventListener('change', () => ctx.release());
  const writeColor = (opts) => {
    const a = alpha.value.trim() === '' ? 1 : Number(alpha.value);
    if (!Number.isFinite(a)) return;
    change((r, i) => { r[i].color = joinColor(pick.value, a); return i; }, sel(), opts);
  };
  pick.addEventListener('input', () => writeColor({ gesture: `${path}#pick`, draft: true }));
  pick.addEventListener('change', () => { writeColor({ gesture: `${path}#pick` }); ctx.release(); });
  alpha.addEventListener('input', () => writeColor({ gesture: `${path}#alpha` }));
  alpha.addEventListener('change', () => ctx.release());
  del.addEventListener('click', () => {
    if (ramp.length <= 1) return;
    change((r, i) => { r.splice(i, 1); return Math.max(0, i - 1); }, sel());
    ctx.release();
  });
  add.addEventListener('click', () => {
    let best = 0.5;
    if (ramp.length) {
      const pts = [0, ...ramp.map((s) => s.at), 1];
      let gap = -1;
      for (let i = 1; i < pts.length; i++) if (pts[i] - pts[i - 1] > gap) { gap = pts[i] - pts[i - 1]; best = (pts[i] + pts[i - 1]) / 2; }
    }
    const t = round(best, 3);
    change((r) => { r.push({ at: t, color: sampleRamp(r, t) }); return r.length - 1; }, 0);
    ctx.release();
  });

  ctx.binder.add(path, (v) => { ramp = Array.isArray(v) ? v : []; renderHandles(); });
  const slot = registerErrorSlot(ctx, path, [at, pick, alpha]);
  return h('div', { class: 'ctl ramp' },
    h('span', { class: 'ramp-title' }, 'Ramp K(u)'),
    h('div', { class: 'ramp-axis', 'aria-hidden': 'true' }, h('span', {}, 'u = 0'), h('span', {}, 'π')),
    bar,
    h('div', { class: 'ramp-fields' },
      h('label', { for: atId }, 'Stop at'), at, pick, h('span', { class: 'alpha-label', 'aria-hidden': 'true' }, 'A'), alpha),
    h('div', { class: 'ramp-buttons' }, add, del),
    slot);
}
