// controls.js — the editor's form controls, each bound to a JSON path of the style.
//
// A control reads its value from the document through a Binder (so undo, import and
// presets update every control in place without rebuilding the panel, which would break a
// drag in progress) and writes through ctx.set(path, value, {gesture, draft}). Each
// control owns an error slot registered under its path, where the server's message for
// that path is shown (see Errors). Every input gets an accessible name.
// Does NOT: know which controls exist (layers.js, lights.js and main.js build them).

import { getPath, splitColor, joinColor } from './doc.js';

let idCounter = 0;
export const uid = (prefix = 'c') => `${prefix}${++idCounter}`;

// h('div', {class: 'x', onclick: fn}, child, 'text', ...)
export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith('on') && typeof v === 'function') el.addEventListener(k.slice(2), v);
    else if (k === 'class') el.className = v;
    else if (k === 'dataset') Object.assign(el.dataset, v);
    else if (k === 'text') el.textContent = v;
    else if (k in el && typeof v !== 'string') el[k] = v;
    else el.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children.flat()) if (c !== null && c !== undefined && c !== false) el.append(c);
  return el;
}

// Values bound to paths; sync() pushes a document into every bound control.
export class Binder {
  constructor() { this.items = []; }
  add(path, apply, el = null) { this.items.push({ path, apply, el }); }
  clear() { this.items = []; }
  sync(doc) {
    for (const it of this.items) {
      // A field being typed into keeps what the user typed ("0." is not yet 0).
      if (it.el && it.el === document.activeElement && it.el.type !== 'range' && it.el.type !== 'checkbox') continue;
      it.apply(getPath(doc, it.path), doc);
    }
  }
}

// Error messages from the server, placed by JSON path. The slot of the longest registered
// path that is a prefix of the error's path gets the message ("layers[1].ramp[2].at" falls
// back to "layers[1].ramp", then "layers[1]").
export class Errors {
  constructor(globalSlot) { this.slots = new Map(); this.globalSlot = globalSlot; this.current = null; }
  register(path, slot, inputs) { this.slots.set(path, { slot, inputs }); }
  clearRegistrations() { this.slots.clear(); }
  clear() {
    for (const { slot, inputs } of this.slots.values()) {
      slot.hidden = true; slot.textContent = '';
      for (const i of inputs) i.removeAttribute('aria-invalid');
    }
    this.globalSlot.hidden = true; this.globalSlot.textContent = '';
    this.current = null;
  }
  // Returns the slot that took the message (null: the global one).
  show(err) {
    this.clear();
    this.current = err;
    const path = err.path || '';
    let target = null;
    for (let p = path; p; p = p.replace(/(\.[^.[\]]+|\[\d+\])$/, '')) {
      if (this.slots.has(p)) { target = this.slots.get(p); break; }
      if (!/(\.[^.[\]]+|\[\d+\])$/.test(p)) break;
    }
    const text = err.line ? `line ${err.line}, column ${err.column}: ${err.message}` : err.message;
    if (target) {
      target.slot.textContent = text;
      target.slot.dataset.path = path;
      target.slot.hidden = false;
      for (const i of target.inputs) i.setAttribute('aria-invalid', 'true');
      // A message in a collapsed panel would be invisible: open the panels around it.
      for (let d = target.slot.closest('details'); d; d = d.parentElement && d.parentElement.closest('details')) d.open = true;
      target.slot.scrollIntoView({ block: 'nearest' });
    }
    // The global line always says what happened, so an error is never only off-screen.
    this.globalSlot.textContent = (path ? `${path}: ` : '') + text;
    this.globalSlot.hidden = false;
    return target ? target.slot : null;
  }
  // Re-applies the current error after a panel was rebuilt.
  reapply() { if (this.current) this.show(this.current); }
}

function errorSlot(ctx, path, inputs) {
  const slot = h('p', { class: 'field-error', id: uid('err'), hidden: true, role: 'alert' });
  for (const i of inputs) i.setAttribute('aria-describedby', slot.id);
  ctx.errors.register(path, slot, inputs);
  return slot;
}

// A value given as a variation (docs/STYLE.md: {"keys": ...} or {"by": ...}) instead of a
// constant: the control shows what it is, its inputs are disabled (they cannot edit a
// curve), and "×" turns it back into a constant (the first key's or to[0]'s value).
const isVariation = (v) => v !== null && typeof v === 'object' && !Array.isArray(v);
function describeVariation(v) {
  if (Array.isArray(v.keys)) return `keyframed (${v.keys.length} key${v.keys.length === 1 ? '' : 's'}, ${v.interp || 'linear'})`;
  return `mapped by ${v.by}${v.from ? ` ${v.from[0]}→${v.from[1]}` : ''}`;
}
function constantOf(v) {
  if (Array.isArray(v.keys) && v.keys.length) return v.keys[0][1];
  if (Array.isArray(v.to)) return v.to[0];
  return undefined;
}
function variationChip(ctx, path, inputs) {
  const text = h('span', { class: 'vary-text' });
  const clear = h('button', { type: 'button', class: 'vary-clear', title: 'replace the variation by a constant', 'aria-label': `${path}: make constant` }, '×');
  const chip = h('div', { class: 'vary', hidden: true, dataset: { path } }, text, clear);
  clear.addEventListener('click', () => {
    const v = getPath(ctx.doc(), path);
    if (!isVariation(v)) return;
    ctx.set(path, constantOf(v), {});
    ctx.release();
  });
  ctx.binder.add(path, (v) => {
    const on = isVariation(v);
    chip.hidden = !on;
    if (on) text.textContent = describeVariation(v);
    for (const el of inputs) el.disabled = on;
  });
  return chip;
}

const fmtNum = (v) => (typeof v === 'number' && Number.isFinite(v) ? String(Number(v.toFixed(4))) : (v ?? ''));

// A slider with a numeric field. spec: {path, label, symbol, unit, min, max, step, help}.
// The slider covers a useful range; the field takes any number, the server judges it.
export function numberControl(ctx, spec) {
  const id = uid('n');
  const unitText = spec.unit === '°' ? 'degrees' : spec.unit === '×' ? 'times' : '';
  const name = [spec.label, spec.symbol].filter(Boolean).join(' ') + (unitText ? ` (${unitText})` : '');
  const range = h('input', { type: 'range', min: spec.min, max: spec.max, step: spec.step, id: id + 'r', 'aria-label': name, title: spec.help, dataset: { path: spec.path } });
  const num = h('input', { type: 'number', step: spec.step, id: id, 'aria-label': `${name}, value`, title: spec.help, dataset: { path: spec.path }, inputmode: 'decimal' });
  let dragging = false, gesture = null;
  const newGesture = () => `${spec.path}#${uid('g')}`;
  range.addEventListener('pointerdown', () => { dragging = true; gesture = newGesture(); ctx.beginDrag && ctx.beginDrag(); });
  const endDrag = () => { if (dragging) { dragging = false; ctx.release(); } };
  range.addEventListener('pointerup', endDrag);
  range.addEventListener('lostpointercapture', endDrag);
  range.addEventListener('input', () => {
    num.value = fmtNum(Number(range.value));
    ctx.set(spec.path, Number(range.value), { gesture: gesture || newGesture(), draft: dragging });
  });
  range.addEventListener('change', () => { if (!dragging) { gesture = null; ctx.release(); } });
  num.addEventListener('input', () => {
    if (num.value.trim() === '') return;
    const v = Number(num.value);
    if (!Number.isFinite(v)) return;
    range.value = String(v);
    ctx.set(spec.path, v, { gesture: `${spec.path}#field` });
  });
  num.addEventListener('change', () => ctx.release());
  num.addEventListener('blur', () => ctx.binder.sync(ctx.doc()));
  ctx.binder.add(spec.path, (v) => { range.value = String(isVariation(v) ? spec.min : v ?? spec.min); }, range);
  ctx.binder.add(spec.path, (v) => { num.value = isVariation(v) ? '' : fmtNum(v); }, num);
  const sym = spec.symbol ? h('span', { class: 'sym' }, ` ${spec.symbol}`) : null;
  return h('div', { class: 'ctl num' },
    h('label', { for: id, title: spec.help }, spec.label, sym, spec.unit ? h('span', { class: 'unit' }, ` ${spec.unit}`) : null),
    range, num, variationChip(ctx, spec.path, [range, num]), errorSlot(ctx, spec.path, [range, num]));
}

// options: [[value, label], ...]; parse turns the option's string back into the value.
export function selectControl(ctx, { path, label, options, parse = (s) => s, help, onchange }) {
  const id = uid('s');
  const sel = h('select', { id, title: help, dataset: { path } });
  for (const [v, l] of options) sel.append(h('option', { value: String(v) }, l));
  sel.addEventListener('change', () => {
    ctx.set(path, parse(sel.value), {});
    ctx.release();
    onchange && onchange(sel.value);
  });
  ctx.binder.add(path, (v) => { sel.value = String(v); }, sel);
  return h('div', { class: 'ctl sel' }, h('label', { for: id, title: help }, label), sel, errorSlot(ctx, path, [sel]));
}

export function checkControl(ctx, { path, label, help }) {
  const id = uid('k');
  const box = h('input', { type: 'checkbox', id, title: help, dataset: { path } });
  box.addEventListener('change', () => { ctx.set(path, box.checked, {}); ctx.release(); });
  ctx.binder.add(path, (v) => { box.checked = !!v; }, box);
  return h('div', { class: 'ctl check' }, box, h('label', { for: id, title: help }, label), errorSlot(ctx, path, [box]));
}

export function textControl(ctx, { path, label, help, maxlength = 63 }) {
  const id = uid('t');
  const input = h('input', { type: 'text', id, title: help, maxlength, dataset: { path }, spellcheck: 'false' });
  input.addEventListener('input', () => ctx.set(path, input.value, { gesture: `${path}#text` }));
  input.addEventListener('change', () => ctx.release());
  ctx.binder.add(path, (v) => { input.value = v ?? ''; }, input);
  return h('div', { class: 'ctl text' }, h('label', { for: id }, label), input, errorSlot(ctx, path, [input]));
}

// "#rrggbb[aa]": a colour picker for the hue and a field for the alpha (0..1).
export function colorControl(ctx, { path, label, help }) {
  const id = uid('col');
  const pick = h('input', { type: 'color', id, title: help, 'aria-label': `${label} colour`, dataset: { path } });
  const alpha = h('input', { type: 'number', min: 0, max: 1, step: 0.01, title: 'alpha (0 transparent, 1 opaque)', 'aria-label': `${label} alpha`, class: 'alpha', dataset: { path } });
  const write = (opts) => {
    const a = alpha.value.trim() === '' ? 1 : Number(alpha.value);
    if (!Number.isFinite(a)) return;
    ctx.set(path, joinColor(pick.value, a), opts);
  };
  pick.addEventListener('input', () => write({ gesture: `${path}#pick`, draft: true }));
  pick.addEventListener('change', () => { write({ gesture: `${path}#pick` }); ctx.release(); });
  alpha.addEventListener('input', () => write({ gesture: `${path}#alpha` }));
  alpha.addEventListener('change', () => ctx.release());
  const shown = (v) => (isVariation(v) ? constantOf(v) : v);
  ctx.binder.add(path, (v) => { pick.value = splitColor(shown(v)).hex; }, pick);
  ctx.binder.add(path, (v) => { alpha.value = String(Number(splitColor(shown(v)).alpha.toFixed(3))); }, alpha);
  return h('div', { class: 'ctl color' }, h('label', { for: id }, label), pick,
    h('span', { class: 'alpha-label', 'aria-hidden': 'true', title: 'alpha' }, 'A'), alpha,
    variationChip(ctx, path, [pick, alpha]), errorSlot(ctx, path, [pick, alpha]));
}

export function registerErrorSlot(ctx, path, inputs) { return errorSlot(ctx, path, inputs); }
