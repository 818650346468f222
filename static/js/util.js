// Small DOM and formatting helpers shared by the UI modules. Views find their elements
// inside their own root; `$` (by id, page-wide) stays for self-contained panels that own a
// set of ids of their own.

export const $ = (id) => document.getElementById(id);

/** Statuses of a job that is not over yet. */
export const ACTIVE = new Set(["queued", "running"]);

// Track colours: saturated hues that the sample scenes' movers and backgrounds avoid.
export const PALETTE = ["#39ff14", "#ffe600", "#ff3df5", "#00d0ff", "#ff8c00", "#ffffff",
                        "#a98bff", "#ff5e5e", "#7dffd4", "#c8ff00"];

export const trackColour = (id) => PALETTE[(Math.max(1, id) - 1) % PALETTE.length];

/** el("button", {class: "x", text: "Go", onclick: f}, ...children) */
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs)) {
    if (value === undefined || value === null || value === false) continue;
    if (key === "class") node.className = value;
    else if (key === "text") node.textContent = value;
    else if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
    else node.setAttribute(key, value === true ? "" : value);
  }
  for (const child of children) {
    if (child !== null && child !== undefined) node.append(child);
  }
  return node;
}

export function formatBytes(n) {
  if (!Number.isFinite(n)) return "";
  const units = ["B", "KB", "MB", "GB"];
  let i = 0;
  while (n >= 1024 && i < units.length - 1) { n /= 1024; i += 1; }
  return `${n.toFixed(i === 0 ? 0 : 1)} ${units[i]}`;
}

export const fmt = (x, digits = 1) => (Number.isFinite(x) ? x.toFixed(digits) : "–");
export const plural = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;
export const shortId = (id) => String(id).slice(0, 8);

export function formatTime(iso) {
  if (!iso) return "";
  const d = new Date(iso);
  return Number.isNaN(d.getTime()) ? iso : d.toLocaleTimeString();
}

/** "14:03:12" today, else "12 Mar 14:03" (when an upload arrived, to tell copies apart). */
export function formatWhen(iso) {
  if (!iso) return "";
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  if (d.toDateString() === new Date().toDateString()) return d.toLocaleTimeString();
  return `${d.toLocaleDateString(undefined, { day: "numeric", month: "short" })} ${d.toLocaleTimeString(undefined, { hour: "2-digit", minute: "2-digit" })}`;
}

/**
 * The page's one way of saying no: "<what the user tried> refused: <the server's detail>",
 * shown as {text, kind: "error"} in the message line of the part the user acted in.
 */
export function refusal(what, error) {
  const detail = error && error.detail !== undefined ? error.detail : String(error);
  return { text: `${what} refused: ${detail}`, kind: "error" };
}

/** Write a {text, kind} message (or null) into a message element. */
export function showMessage(node, message) {
  const text = message ? message.text : "";
  const kind = message ? message.kind || "" : "";
  if (node.textContent !== text) node.textContent = text;
  const cls = `message ${kind}`.trim();
  if (node.className !== cls) node.className = cls;
  node.setAttribute("role", kind === "error" ? "alert" : "status");
}

export const dpr = () => window.devicePixelRatio || 1;

/**
 * Size a canvas to its container's width (at most maxHeightPx tall) with the aspect
 * aspectW:aspectH, its backing store at devicePixelRatio. Returns {w, h, scale} with
 * scale = backing pixels per aspect unit (per video pixel when the aspect is the video's).
 */
export function fitCanvas(canvas, aspectW, aspectH, maxHeightPx) {
  const parent = canvas.parentElement;
  let cssW = parent.clientWidth || 320;
  if (maxHeightPx && cssW * aspectH / aspectW > maxHeightPx) cssW = maxHeightPx * aspectW / aspectH;
  const cssH = cssW * aspectH / aspectW;
  canvas.style.width = `${Math.round(cssW)}px`;
  canvas.style.height = `${Math.round(cssH)}px`;
  const w = Math.max(1, Math.round(cssW * dpr()));
  const h = Math.max(1, Math.round(cssH * dpr()));
  if (canvas.width !== w) canvas.width = w;
  if (canvas.height !== h) canvas.height = h;
  return { w, h, scale: w / aspectW };
}
