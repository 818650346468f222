// The REST API (SPEC.md), with an optional bearer token asked for on the first 401,
// and video frames fetched as JPEG into a small cache.

import { $ } from "./util.js";

let token = sessionStorage.getItem("psotrack-token") || "";
let serverVersion = "";
let onTokenChanged = () => {};

export const hasToken = () => Boolean(token);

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
    setServerStatus(false, "cannot reach the server");
    throw new ApiError(0, "cannot reach the server; is `psotrack serve` still running?");
  }
  if (response.status === 401) {
    setServerStatus(false, "access token needed");
    showTokenBar();
  }
  if (!response.ok) throw new ApiError(response.status, await errorDetail(response));
  setServerStatus(true);
  if (raw) return response;
  return response.status === 204 ? null : response.json();
}

export function showTokenBar() {
  $("token-bar").hidden = false;
  $("token-input").focus();
}

export function initToken(changed) {
  onTokenChanged = changed;
  $("token-form").addEventListener("submit", (event) => {
    event.preventDefault();
    token = $("token-input").value.trim();
    sessionStorage.setItem("psotrack-token", token);
    $("token-bar").hidden = true;
    onTokenChanged();
  });
}

export function setServerStatus(ok, text = "") {
  const node = $("server-status");
  node.classList.toggle("bad", !ok);
  node.textContent = ok ? `server ok${serverVersion ? ` · v${serverVersion}` : ""}` : text;
}

export async function loadHealth() {
  try {
    const health = await api("/api/health");
    serverVersion = health.version || "";
    setServerStatus(true);
    $("version").textContent = serverVersion ? `psotrack ${serverVersion}.` : "";
  } catch (_) { /* shown in the header */ }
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
