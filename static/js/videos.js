// The clips the server can track (uploads and samples), as a table with a "Track" button (and "Remove" for uploads).

import { api } from "./api.js";
import { state } from "./state.js";
import { $, el, fmt, formatBytes } from "./util.js";

let onChoose = () => {};
let onChanged = () => {};

/** chosen(videoId): the user wants to track it; changed(selectId): the list was reloaded. */
export function initVideos({ chosen, changed }) {
  onChoose = chosen;
  onChanged = changed;
}

export async function loadVideos(selectId) {
  try {
    state.videos = await api("/api/videos");
  } catch (error) {
    $("video-rows").replaceChildren(el("tr", {}, el("td", { colspan: 5, text: error.detail })));
    return;
  }
  render();
  onChanged(selectId);
}

function render() {
  const rows = state.videos.map((v) => el("tr", { "data-video-id": v.video_id },
    el("th", { scope: "row" }, v.name, v.sample ? el("span", { class: "badge", text: "sample" }) : null),
    el("td", { text: String(v.frames) }),
    el("td", { text: `${v.width}×${v.height}, ${fmt(v.fps)} fps` }),
    el("td", { text: formatBytes(v.size_bytes) }),
    el("td", {}, el("div", { class: "row-actions" }, el("button", {
      type: "button", class: "small", "aria-label": `Track ${v.name}`, text: "Track",
      onclick: () => onChoose(v.video_id),
    }), v.sample ? null : el("button", {
      type: "button", class: "small danger", "aria-label": `Remove ${v.name}`, text: "Remove",
      onclick: () => remove(v),
    })))));
  if (!rows.length) rows.push(el("tr", {}, el("td", { colspan: 5, text: "No videos yet: upload one." })));
  $("video-rows").replaceChildren(...rows);
}

async function remove(video) {
  if (!window.confirm(`Remove the uploaded video “${video.name}” from the server?`)) return;
  const message = $("upload-message");
  try {
    await api(`/api/videos/${encodeURIComponent(video.video_id)}`, { method: "DELETE" });
    message.className = "message ok";
    message.textContent = `Removed “${video.name}”.`;
  } catch (error) {  // e.g. 409 while a job tracks it
    message.className = "message error";
    message.textContent = `Could not remove “${video.name}”: ${error.detail}`;
  }
  loadVideos();
}
