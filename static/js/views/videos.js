// The clips the server can track (root: #video-list): uploads with when they arrived and a
// short id (two uploads of one file look alike otherwise), then the samples; "Track" picks
// one for the job form, "Remove" deletes an upload.

import { chooseVideo, removeVideo } from "../actions.js";
import { changed, subscribe } from "../store.js";
import { el, fmt, formatBytes, formatWhen, shortId } from "../util.js";

/** "uploaded 14:03:12 · id d80c471e" for an upload, "sample" for a sample. */
export function videoOrigin(v) {
  return v.sample ? "sample" : `uploaded ${formatWhen(v.created_at) || "(time unknown)"} · id ${shortId(v.video_id)}`;
}

export function mountVideos(root) {
  const body = root.querySelector("#video-rows");
  subscribe((s, p) => {
    if (!changed(s, p, (x) => x, "videos", "videosError")) return;
    if (s.videosError) {
      body.replaceChildren(el("tr", {}, el("td", { colspan: 5, class: "message error", text: s.videosError })));
      return;
    }
    if (s.videos === null) return;
    const rows = s.videos.map((v) => el("tr", { "data-video-id": v.video_id },
      el("th", { scope: "row" }, v.name, v.sample ? el("span", { class: "badge", text: "sample" }) : null,
         v.sample ? null : el("span", { class: "video-origin", text: videoOrigin(v) })),
      el("td", { text: String(v.frames) }),
      el("td", { text: `${v.width}×${v.height}, ${fmt(v.fps)} fps` }),
      el("td", { text: formatBytes(v.size_bytes) }),
      el("td", {}, el("div", { class: "row-actions" }, el("button", {
        type: "button", class: "small", "aria-label": `Track ${v.name}`, text: "Track",
        onclick: () => chooseVideo(v.video_id),
      }), v.sample ? null : el("button", {
        type: "button", class: "small danger", "aria-label": `Remove ${v.name}`, text: "Remove",
        onclick: () => {
          if (window.confirm(`Remove the uploaded video “${v.name}” (${videoOrigin(v)}) from the server?`)) removeVideo(v);
        },
      })))));
    if (!rows.length) rows.push(el("tr", {}, el("td", { colspan: 5, text: "No videos yet: upload one." })));
    body.replaceChildren(...rows);
  });
}
