// 5. The live viser viewer: an iframe to it (and a link) when the server runs it.
// `loadViewer()` resolves to whether it runs.

import { api, withToken } from "./api.js";
import { $, el } from "./util.js";

const DEFAULT_VIEWER_PORT = 8080;

export async function loadViewer() {
  const message = $("viewer-message");
  const wrap = $("viewer-frame-wrap");
  let info = null;
  try { info = await api("/api/viewer"); } catch (_) { info = null; }
  const host = window.location.hostname || "127.0.0.1";
  const link = (url, text) => el("a", { href: url, target: "_blank", rel: "noopener", text });
  if (info && info.enabled) {
    // Through the relay (/viser/) the token travels once in the address; viser's own port
    // has no access check, so it is never sent there.
    const base = info.url || `${window.location.protocol}//${host}:${info.port || DEFAULT_VIEWER_PORT}/`;
    const url = new URL(base, window.location.href).pathname.startsWith("/viser") ? withToken(base) : base;
    message.replaceChildren(
      "Every particle's window, the candidates, the chosen window per track and the trails, live; " +
      "its sliders retune the running job. ", link(url, "Open it in a new tab"), ".");
    if (!wrap.querySelector("iframe")) {
      wrap.append(el("iframe", { src: url, title: "Live viser viewer", loading: "lazy", allow: "fullscreen" }));
    }
    wrap.hidden = false;
    $("viewer-link").href = url;
    $("viewer-link").target = "_blank";
    return true;
  } else {
    const url = `${window.location.protocol}//${host}:${DEFAULT_VIEWER_PORT}/`;
    message.replaceChildren(
      info ? "The live viewer is not running on this server (it was started with --no-viewer). "
           : "Could not ask the server about the live viewer. ",
      "When it runs it is usually at ", link(url, url), ".");
    wrap.hidden = true;
  }
  return false;
}
