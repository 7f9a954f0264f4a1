// lights.js — the lights panel: add and remove lights, their id, type, space and
// direction, set by dragging on a small shaded sphere (the gizmo).
//
// The gizmo shows the unit sphere seen along −z (x right, y up, z toward the viewer: the
// camera frame; for a world-space light, the world frame seen from +z). Dragging puts the
// light over the point under the pointer on the front hemisphere; with "behind" ticked it
// goes on the back one. Arrow keys nudge it by 5° (Shift: 15°). A point light keeps its
// distance and moves along the same directions. Removing a light renumbers the layers'
// light indices so every layer keeps its light (layers on the removed one fall back to 0).
// Does NOT: render anything but the gizmo.

import { h, uid, numberControl, selectControl, textControl, registerErrorSlot } from './controls.js';
import { defaultLight, normalize3, round } from './doc.js';

export function lightsPanel(ctx, doc) {
  const list = h('div', { class: 'lights' });
  doc.lights.forEach((l, i) => list.append(lightCard(ctx, doc, i)));
  const add = h('button', {
    type: 'button', class: 'small', disabled: doc.lights.length >= 8, title: 'Add a light (at most 8)',
    onclick: () => {
      ctx.set('lights', null, { mutate: (d) => {
        const ids = new Set(d.lights.map((l) => l.id));
        let n = d.lights.length + 1;
        while (ids.has(`light${n}`)) n++;
        d.lights.push({ ...defaultLight(n), id: `light${n}`, direction: [-0.5, 0.5, 0.7] });
      } });
      ctx.release();
    },
  }, '+ Light');
  return h('div', {}, list, h('div', { class: 'row-buttons' }, add), registerErrorSlot(ctx, 'lights', [add]));
}

function lightCard(ctx, doc, i) {
  const l = doc.lights[i];
  const p = `lights[${i}]`;
  const vecKey = l.type === 'point' ? 'position' : 'direction';
  const remove = h('button', {
    type: 'button', class: 'small danger', disabled: doc.lights.length <= 1,
    'aria-label': `Remove light ${l.id || i}`, title: 'Remove this light (a style keeps at least one)',
    onclick: () => {
      ctx.set('lights', null, { mutate: (d) => removeLight(d, i) });
      ctx.release();
    },
  }, 'Remove');
  const gizmo = sphereGizmo(ctx, `${p}.${vecKey}`, l.type === 'point', l.id || `light ${i + 1}`);
  const typeSel = selectControl(ctx, {
    path: `${p}.type`, label: 'Type', options: [['directional', 'directional'], ['point', 'point']],
    help: 'directional: a direction toward the light; point: a position',
  });
  // Switching type swaps direction <-> position (the other field is not allowed).
  typeSel.querySelector('select').addEventListener('change', () => {
    ctx.set(p, null, { mutate: (d) => {
      const L = d.lights[i];
      if (L.type === 'point' && L.direction) { L.position = L.direction.map((x) => round(x * 3)); delete L.direction; }
      if (L.type === 'directional' && L.position) { L.direction = normalize3(L.position).map((x) => round(x)); delete L.position; }
    } });
  });
  const comps = h('div', { class: 'vec' }, ...['x', 'y', 'z'].map((axis, k) => numberControl(ctx, {
    path: `${p}.${vecKey}[${k}]`, label: axis, min: vecKey === 'position' ? -10 : -1, max: vecKey === 'position' ? 10 : 1, step: 0.01,
    help: `${vecKey} ${axis} (${l.space || 'camera'} space${axis === 'z' ? ', + toward the viewer' : ''})`,
  })));
  return h('section', { class: 'light card', 'aria-label': `Light ${l.id || i + 1}` },
    h('div', { class: 'card-head' }, h('span', { class: 'light-index' }, `#${i}`),
      textControl(ctx, { path: `${p}.id`, label: 'Id', help: 'name layers may use to refer to this light', maxlength: 31 }), remove),
    h('div', { class: 'light-body' }, gizmo,
      h('div', { class: 'light-fields' }, typeSel,
        selectControl(ctx, { path: `${p}.space`, label: 'Space', options: [['camera', 'camera'], ['world', 'world']],
          help: 'camera: the light turns with the view (embossing effects); world: fixed in the scene' }))),
    comps, registerErrorSlot(ctx, p, [remove]));
}

export function removeLight(d, i) {
  d.lights.splice(i, 1);
  for (const layer of d.layers) {
    if (typeof layer.light === 'number') {
      if (layer.light === i) layer.light = 0;
      else if (layer.light > i) layer.light--;
    } else if (typeof layer.light === 'string' && !d.lights.some((L) => L.id === layer.light)) {
      layer.light = 0;
    }
  }
}

// The sphere gizmo bound to a 3-vector path. For a point light the vector is a position:
// the gizmo edits its direction and keeps its length.
function sphereGizmo(ctx, path, isPoint, name) {
  const size = 104;
  const canvas = h('canvas', {
    class: 'gizmo', width: size * 2, height: size * 2, tabindex: 0, role: 'slider',
    'aria-label': `Direction of ${name}: drag on the sphere, or arrow keys`,
    'aria-valuetext': '', title: 'Drag to place the light; arrow keys nudge it (Shift: more)',
  });
  canvas.style.width = canvas.style.height = `${size}px`;
  const behindId = uid('b');
  const behind = h('input', { type: 'checkbox', id: behindId, title: 'Put the light behind the object (negative z)' });
  let vec = [0, 0, 1];
  let gesture = null;
  const len = () => (isPoint ? Math.hypot(...vec) || 3 : 1);

  const write = (dir, opts) => {
    const n = normalize3(dir);
    const L = len();
    ctx.set(path, n.map((x) => round(x * L)), opts);
  };

  const fromPointer = (ev) => {
    const r = canvas.getBoundingClientRect();
    let x = ((ev.clientX - r.left) / r.width) * 2 - 1;
    let y = -(((ev.clientY - r.top) / r.height) * 2 - 1);
    const rr = Math.hypot(x, y);
    if (rr > 1) { x /= rr; y /= rr; }
    const z = Math.sqrt(Math.max(0, 1 - x * x - y * y)) * (behind.checked ? -1 : 1);
    return [x, y, z];
  };
  canvas.addEventListener('pointerdown', (ev) => {
    canvas.setPointerCapture(ev.pointerId);
    gesture = `${path}#${uid('g')}`;
    write(fromPointer(ev), { gesture, draft: true });
  });
  canvas.addEventListener('pointermove', (ev) => {
    if (!gesture) return;
    write(fromPointer(ev), { gesture, draft: true });
  });
  const end = () => { if (gesture) { gesture = null; ctx.release(); } };
  canvas.addEventListener('pointerup', end);
  canvas.addEventListener('lostpointercapture', end);
  canvas.addEventListener('keydown', (ev) => {
    const step = (ev.shiftKey ? 15 : 5) * Math.PI / 180;
    const n = normalize3(vec);
    let az = Math.atan2(n[0], n[2]), el = Math.asin(Math.max(-1, Math.min(1, n[1])));
    if (ev.key === 'ArrowLeft') az -= step;
    else if (ev.key === 'ArrowRight') az += step;
    else if (ev.key === 'ArrowUp') el = Math.min(Math.PI / 2, el + step);
    else if (ev.key === 'ArrowDown') el = Math.max(-Math.PI / 2, el - step);
    else return;
    ev.preventDefault();
    write([Math.cos(el) * Math.sin(az), Math.sin(el), Math.cos(el) * Math.cos(az)], { gesture: `${path}#key` });
    ctx.release();
  });
  behind.addEventListener('change', () => {
    const n = normalize3(vec);
    const z = Math.abs(n[2]) < 1e-3 ? 0.05 : Math.abs(n[2]);
    write([n[0], n[1], behind.checked ? -z : z], {});
    ctx.release();
  });

  ctx.binder.add(path, (v) => {
    if (Array.isArray(v) && v.length === 3 && v.every(Number.isFinite)) vec = v;
    const n = normalize3(vec);
    behind.checked = n[2] < 0;
    canvas.setAttribute('aria-valuetext', `x ${n[0].toFixed(2)}, y ${n[1].toFixed(2)}, z ${n[2].toFixed(2)}`);
    drawGizmo(canvas, n);
  });
  return h('div', { class: 'gizmo-wrap' }, canvas,
    h('div', { class: 'ctl check' }, behind, h('label', { for: behindId }, 'behind')));
}

// A Lambert-shaded sphere lit from n, with a dot where the light is.
function drawGizmo(canvas, n) {
  const g = canvas.getContext('2d');
  const W = canvas.width, R = W / 2 - 4;
  const img = g.createImageData(W, W);
  for (let py = 0; py < W; py++) {
    for (let px = 0; px < W; px++) {
      const x = (px + 0.5 - W / 2) / R, y = -(py + 0.5 - W / 2) / R;
      const r2 = x * x + y * y;
      const o = (py * W + px) * 4;
      if (r2 > 1) { img.data[o + 3] = 0; continue; }
      const z = Math.sqrt(1 - r2);
      const d = Math.max(0, x * n[0] + y * n[1] + z * n[2]);
      const v = 40 + 190 * d;
      img.data[o] = v; img.data[o + 1] = v * 0.97; img.data[o + 2] = v * 0.92;
      img.data[o + 3] = r2 > 0.97 ? 255 * (1 - r2) / 0.03 : 255;
    }
  }
  g.putImageData(img, 0, 0);
  const cx = W / 2 + n[0] * R, cy = W / 2 - n[1] * R;
  g.lineWidth = 3;
  g.beginPath();
  g.arc(cx, cy, 9, 0, Math.PI * 2);
  g.strokeStyle = '#ffcc33';
  if (n[2] >= 0) { g.fillStyle = '#ffcc33'; g.fill(); } else { g.setLineDash([4, 3]); }
  g.stroke();
  g.setLineDash([]);
}
