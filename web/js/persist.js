// persist.js — keeping the style across reloads and in links.
//
// The style lives in the URL fragment (#style=<base64url of its JSON>) so that a copied
// link reopens it, and in localStorage so that a plain reload keeps it. The fragment
// wins over storage. Writes are debounced and use history.replaceState, so editing does
// not fill the browser's back button. Does NOT: validate (a bad link is reported by the
// caller and the editor falls back to storage, then to the default style).

const KEY = 'primshade.style';
const SAVE_MS = 250;

export function encodeStyle(doc) {
  const bytes = new TextEncoder().encode(JSON.stringify(doc));
  let bin = '';
  for (let i = 0; i < bytes.length; i += 0x8000) bin += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
  return btoa(bin).replace(/\+/g, '-').replace(/\//g, '_').replace(/=+$/, '');
}

export function decodeStyle(text) {
  const b64 = text.replace(/-/g, '+').replace(/_/g, '/');
  const bin = atob(b64 + '='.repeat((4 - (b64.length % 4)) % 4));
  const bytes = Uint8Array.from(bin, (c) => c.charCodeAt(0));
  return JSON.parse(new TextDecoder().decode(bytes));
}

// The style named by the fragment: {doc} / {error} / null when the fragment has none.
export function fromFragment(hash = location.hash) {
  const m = /(?:^#|&)style=([A-Za-z0-9_-]+)/.exec(hash);
  if (!m) return null;
  try { return { doc: decodeStyle(m[1]), text: m[1] }; } catch (e) { return { error: `the link's style could not be read (${e.message})` }; }
}

export function fromStorage() {
  try {
    const text = localStorage.getItem(KEY);
    return text ? { doc: JSON.parse(text) } : null;
  } catch {
    return null;
  }
}

export class Saver {
  constructor() { this.timer = null; this.lastFragment = null; }
  schedule(doc) {
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.save(doc), SAVE_MS);
  }
  save(doc) {
    clearTimeout(this.timer);
    this.timer = null;
    const frag = encodeStyle(doc);
    this.lastFragment = frag;
    history.replaceState(history.state, '', `${location.pathname}${location.search}#style=${frag}`);
    try { localStorage.setItem(KEY, JSON.stringify(doc)); } catch { /* private mode or full: the link still works */ }
  }
  // true when a hashchange was not caused by us (a pasted link).
  isForeign(hash) {
    const m = /(?:^#|&)style=([A-Za-z0-9_-]+)/.exec(hash);
    return !!m && m[1] !== this.lastFragment;
  }
}
