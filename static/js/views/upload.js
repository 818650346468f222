// Uploading a clip (root: #upload): a file picker or a drop anywhere on the page, the upload's
// progress (XMLHttpRequest upload events, in actions.js) and the server's reason if it refuses.

import { uploadFile } from "../actions.js";
import { changed, subscribe } from "../store.js";
import { formatBytes, showMessage } from "../util.js";

export function mountUpload(root) {
  const q = (id) => root.querySelector(`#${id}`);
  const input = q("file-input");
  const zone = q("drop-zone");
  input.addEventListener("change", () => {
    if (input.files && input.files[0]) uploadFile(input.files[0]);
    input.value = "";
  });

  // Page-wide drag and drop (a drop anywhere uploads); the highlight is this view's own.
  let depth = 0;
  const hasFiles = (event) => event.dataTransfer && Array.from(event.dataTransfer.types || []).includes("Files");
  const highlight = (on) => {
    zone.classList.toggle("dragging", on);
    document.body.classList.toggle("dragging", on);
  };
  document.addEventListener("dragenter", (event) => {
    if (!hasFiles(event)) return;
    depth += 1;
    highlight(true);
  });
  document.addEventListener("dragleave", () => {
    depth = Math.max(0, depth - 1);
    if (depth === 0) highlight(false);
  });
  document.addEventListener("dragover", (event) => {
    if (!hasFiles(event)) return;
    event.preventDefault();
    event.dataTransfer.dropEffect = "copy";
  });
  document.addEventListener("drop", (event) => {
    if (!hasFiles(event)) return;
    event.preventDefault();
    depth = 0;
    highlight(false);
    const file = event.dataTransfer.files && event.dataTransfer.files[0];
    if (file) uploadFile(file);
  });

  subscribe((s, p) => {
    if (changed(s, p, (x) => x, "uploadMessage")) showMessage(q("upload-message"), s.uploadMessage);
    if (!changed(s, p, (x) => x, "upload")) return;
    const u = s.upload;
    q("upload-box").hidden = !u;
    if (!u) return;
    q("upload-box").classList.toggle("failed", u.phase === "failed");
    q("upload-progress").value = u.percent;
    q("upload-percent").textContent = `${u.percent}%`;
    q("upload-label").textContent = {
      sending: `Uploading ${u.name} (${formatBytes(u.size)})`,
      checking: `Uploaded ${u.name}; the server is checking the video…`,
      done: `Uploaded ${u.name}`,
      failed: `Upload of ${u.name} refused`,
    }[u.phase];
  });
}
