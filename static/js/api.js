// The REST API (SPEC.md): `api()` with the server's `detail` on every error, an optional
// bearer token (asked for on the first 401), `saveDownload()` (every download the page
// offers goes through it), and video frames fetched as JPEG into a small cache. It owns no
// DOM: what it learns about the server goes to the hooks actions.js sets.

let token = sessionStorage.getItem("psotrack-token") || "";
let hooks = { status: (_ok, _text) => {}, unauthorized: () => {} };

export const hasToken = () => Boolean(token);

/** status(ok, text): the server answered or not; unauthorized(): a 401 (a token is needed). */
export function setApiHooks(h) { hooks = { ...hooks, ...h }; }

export function setToken(value) {
  token = value;
  sessionStorage.setItem("psotrack-token", token);
}

/** `url` with the access token as a query parameter, for pages that cannot send a header
 * (the viewer relay sets a cookie from it for its websocket). */
export function withToken(url) {
  if (!token) return url;
  const u = new URL(url, window.location.href);
  u.searchParams.set("token", token);
  return u.toString();
}

export function authHeaders(extra = {}) {
  return token ? { ...extra, Authorization: `Bearer ${token}` } : extra;
}

export class ApiError extends Error {
  constructor(status, detail) {
    super(detail);
    this.status = status;
    this.detail = detail;
  }
}

/** The server's `detail` (SPEC: every error body is {"detail": "..."}). */
export function detailOf(status, statusText, body) {
  if (body && typeof body.detail === "string") return body.detail;
  if (body && body.detail) return JSON.stringify(body.detail);
  return `${status} ${statusText || "error"}`;
}

async function errorDetail(response) {
  let body = null;
  try { body = await response.json(); } catch (_) { /* not JSON */ }
  return detailOf(response.status, response.statusText, body);
}

/** fetch + JSON; throws ApiError(status, detail) for any non-2xx answer. */
export async function api(path, { method = "GET", body, raw = false } = {}) {
  const options = { method, headers: authHeaders() };
  if (body !== undefined) {
    options.headers["Content-Type"] = "application/json";
    options.body = JSON.stringify(body);
  }
  let response;
  try {
    response = await fetch(path, options);
  } catch (_) {
    hooks.status(false, "cannot reach the server");
    throw new ApiError(0, "cannot reach the server; is `psotrack serve` still running?");
  }
  if (response.status === 401) {
    hooks.status(false, "access token needed");
    hooks.unauthorized();
  }
  if (!response.ok) throw new ApiError(response.status, await errorDetail(response));
  hooks.status(true, "");
  if (raw) return response;
  return response.status === 204 ? null : response.json();
}

/** Save a blob as a file named `name`. */
export function saveBlob(blob, name) {
  const url = URL.createObjectURL(blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

/**
 * Download `url` (GET, or POST with a JSON `body`) as a file: the server's
 * Content-Disposition name if it gives one, else `name`. The one way the page downloads:
 * it sends the token, and a refusal comes back as an ApiError with the server's detail.
 */
export async function saveDownload({ url, name, method = "GET", body }) {
  const response = await api(url, { method, body, raw: true });
  const disposition = response.headers.get("Content-Disposition") || "";
  const file = (disposition.match(/filename="([^"]+)"/) || [])[1] || name;
  saveBlob(await response.blob(), file);
  return file;
}

// Frames ------------------------------------------------------------------------------

const frameCache = new Map();  // "video#index" -> Promise<ImageBitmap | HTMLImageElement>
const FRAME_CACHE_MAX = 80;

async function loadImage(url) {
  const response = await fetch(url, { headers: authHeaders() });
  if (!response.ok) throw new ApiError(response.status, await errorDetail(response));
  const blob = await response.blob();
  if (window.createImageBitmap) return createImageBitmap(blob);
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => resolve(img);
    img.onerror = () => reject(new ApiError(0, "the frame did not decode"));
    img.src = URL.createObjectURL(blob);
  });
}

/** Frame `index` (0-based) of a video, decoded; recent frames are cached. */
export function getFrame(videoId, index) {
  const key = `${videoId}#${index}`;
  const hit = frameCache.get(key);
  if (hit) {
    frameCache.delete(key);
    frameCache.set(key, hit);  // most recently used last
    return hit;
  }
  const promise = loadImage(`/api/videos/${encodeURIComponent(videoId)}/frames/${index}`);
  promise.catch(() => frameCache.delete(key));
  frameCache.set(key, promise);
  while (frameCache.size > FRAME_CACHE_MAX) frameCache.delete(frameCache.keys().next().value);
  return promise;
}
