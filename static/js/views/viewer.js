// The live viser viewer (root: #viewer): an iframe to it and a link, when the server runs it.
// While the results play, the embedded viewer is hidden: its WebGL scene (software-rendered
// on machines without a GPU) shares the page's renderer and took the player from 15 to
// ~8 frames/s (benchmarks/bench_player.py --with-viewer). It comes back when playing stops.

import { changed, subscribe } from "../store.js";
import { el } from "../util.js";

export function mountViewer(root) {
  const message = root.querySelector("#viewer-message");
  const wrap = root.querySelector("#viewer-frame-wrap");
  let focused = 0;
  const link = (url, text) => el("a", { href: url, target: "_blank", rel: "noopener", text });
  const note = el("p", { class: "hint", hidden: true,
    text: "The embedded viewer is hidden while the results play, so that playback keeps the clip's rate; " +
          "it comes back when you pause (the new-tab link keeps it running)." });
  wrap.before(note);
  subscribe((s, p) => {
    if (changed(s, p, (x) => x.review, "playing")) {
      const frame = wrap.querySelector("iframe");
      if (frame) frame.style.display = s.review.playing ? "none" : "";
      note.hidden = !(s.review.playing && frame);
    }
    if (s.viewerFocus !== focused) {
      focused = s.viewerFocus;
      root.scrollIntoView({ behavior: "smooth", block: "start" });
    }
    if (!changed(s, p, (x) => x, "viewer") || s.viewer.enabled === null) return;
    const { enabled, url, asked } = s.viewer;
    if (enabled) {
      message.replaceChildren(
        "Every particle's window, the candidates, the chosen window per track and the trails, live; " +
        "its sliders retune the running job. ", link(url, "Open it in a new tab"), ".");
      if (!wrap.querySelector("iframe")) {
        wrap.append(el("iframe", { src: url, title: "Live viser viewer", loading: "lazy", allow: "fullscreen" }));
      }
      wrap.hidden = false;
    } else {
      message.replaceChildren(
        asked ? "The live viewer is not running on this server (it was started with --no-viewer). "
              : "Could not ask the server about the live viewer. ",
        "When it runs it is usually at ", link(url, url), ".");
      wrap.hidden = true;
    }
  });
}
