// 1. Uploading a clip: a file picker or a drop anywhere on the page, with real upload
// progress (XMLHttpRequest upload events) and the server's reason when it refuses.

import { authHeaders, detailOf, showTokenBar } from "./api.js";
import { $, fmt, formatBytes } from "./util.js";

let uploading = false;
let onUploaded = () => {};

function setMessage(text, kind = "") {
  const node = $("upload-message");
  node.textContent = text;
  node.className = `message ${kind}`;
  node.setAttribute("role", kind === "error" ? "alert" : "status");
}

function uploadFile(file) {
  if (uploading) {
    setMessage("An upload is already running; wait for it to finish.", "error");
    return;
  }
  uploading = true;
  const box = $("upload-box");
  const bar = $("upload-progress");
  const percent = $("upload-percent");
  const label = $("upload-label");
  box.hidden = false;
  box.classList.remove("failed");
  bar.value = 0;
  percent.textContent = "0%";
  label.textContent = `Uploading ${file.name} (${formatBytes(file.size)})`;
  setMessage("");

  const form = new FormData();
  form.append("file", file, file.name);
  const xhr = new XMLHttpRequest();
  xhr.open("POST", "/api/videos");
  for (const [key, value] of Object.entries(authHeaders())) xhr.setRequestHeader(key, value);
  xhr.upload.addEventListener("progress", (event) => {
    if (!event.lengthComputable) return;
    const p = Math.round((100 * event.loaded) / event.total);
    bar.value = p;
    percent.textContent = `${p}%`;
  });
  xhr.upload.addEventListener("load", () => {
    bar.value = 100;
    percent.textContent = "100%";
    label.textContent = `Uploaded ${file.name}; the server is checking the video…`;
  });
  const finished = () => {
    uploading = false;
    $("file-input").value = "";
  };
  xhr.addEventListener("load", () => {
    finished();
    let body = null;
    try { body = JSON.parse(xhr.responseText); } catch (_) { /* not JSON */ }
    if (xhr.status === 201 && body) {
      label.textContent = `Uploaded ${file.name}`;
      setMessage(`Added “${body.name}”: ${body.frames} frames, ${body.width}×${body.height}, ` +
                 `${fmt(body.fps)} fps. It is selected below, ready to track.`, "ok");
      onUploaded(body);
      return;
    }
    if (xhr.status === 401) showTokenBar();
    box.classList.add("failed");
    label.textContent = `Upload of ${file.name} refused`;
    const why = xhr.status === 413 ? " (too large)"
      : xhr.status === 415 || xhr.status === 422 ? " (not a usable video)" : "";
    setMessage(`The server refused ${file.name}${why}: ${detailOf(xhr.status, xhr.statusText, body)}`, "error");
  });
  xhr.addEventListener("error", () => {
    finished();
    box.classList.add("failed");
    label.textContent = `Upload of ${file.name} failed`;
    setMessage("The upload was cut off by the server or the network. " +
               "If the file is very large, it may exceed the server's upload limit.", "error");
  });
  xhr.addEventListener("abort", () => {
    finished();
    setMessage("Upload cancelled.", "error");
  });
  xhr.send(form);
}

/** Wire the file input and page-wide drag and drop; `uploaded(video)` gets the 201 body. */
export function initUpload(uploaded) {
  onUploaded = uploaded;
  const input = $("file-input");
  const zone = $("drop-zone");
  input.addEventListener("change", () => {
    if (input.files && input.files[0]) uploadFile(input.files[0]);
  });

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
}
