// history.js — the style being edited, with undo and redo over its edits.
//
// Every change to the style goes through edit() (or replace() for a whole new document),
// which gives listeners the new document. A continuous gesture (dragging a slider,
// orbiting, typing a number) passes a `gesture` key: consecutive edits with the same key
// fold into one undo step, so Ctrl+Z undoes the whole drag, not one pixel of it.
// Does NOT: validate (the server does) or know about the DOM.

const MAX_STEPS = 200;

export class History {
  constructor(doc) {
    this.steps = [structuredClone(doc)];
    this.index = 0;
    this.lastGesture = null;
    this.listeners = new Set();
  }

  get doc() { return this.steps[this.index]; }
  get canUndo() { return this.index > 0; }
  get canRedo() { return this.index < this.steps.length - 1; }

  onChange(fn) { this.listeners.add(fn); return () => this.listeners.delete(fn); }

  // mutate(draft) changes a copy of the document in place. A no-op edit records nothing.
  // info is passed on to the listeners (e.g. {draft: true} while a control is dragged).
  edit(mutate, { gesture = null, ...info } = {}) {
    const next = structuredClone(this.doc);
    mutate(next);
    if (JSON.stringify(next) === JSON.stringify(this.doc)) return false;
    if (gesture !== null && gesture === this.lastGesture && this.index > 0 && !this.canRedo) {
      this.steps[this.index] = next; // same gesture: amend its undo step
    } else {
      this.steps.splice(this.index + 1);
      this.steps.push(next);
      if (this.steps.length > MAX_STEPS) this.steps.shift();
      this.index = this.steps.length - 1;
    }
    this.lastGesture = gesture;
    this.emit({ kind: 'edit', ...info });
    return true;
  }

  // A whole new document (import, preset, link) as one undoable step.
  replace(doc, info = {}) {
    return this.edit((d) => {
      for (const k of Object.keys(d)) delete d[k];
      Object.assign(d, structuredClone(doc));
    }, { ...info, replaced: true });
  }

  // Ends the current gesture so that the next edit starts a new undo step.
  endGesture() { this.lastGesture = null; }

  undo() {
    if (!this.canUndo) return false;
    this.index--;
    this.lastGesture = null;
    this.emit({ kind: 'undo' });
    return true;
  }

  redo() {
    if (!this.canRedo) return false;
    this.index++;
    this.lastGesture = null;
    this.emit({ kind: 'redo' });
    return true;
  }

  emit(info) { for (const fn of this.listeners) fn(this.doc, info); }
}
