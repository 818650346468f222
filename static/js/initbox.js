// The optional initial box (single-target mode): drawn with the mouse (or a finger) on the
// chosen video's first frame, or typed as x, y, w, h; the two stay in step.

import { getFrame } from "./api.js";
import { videoById } from "./state.js";
import { $, PALETTE, dpr, fitCanvas } from "./util.js";

const box = { videoId: null, image: null, xywh: null, dragFrom: null };
const canvas = () => $("init-canvas");
const inputs = () => ["init-x", "init-y", "init-w", "init-h"].map($);

/** Show `videoId`'s first frame and forget any box drawn on another video. */
export async function showVideo(videoId) {
  if (videoId === box.videoId) return;
  box.videoId = videoId;
  box.image = null;
  setBox(null);
  const video = videoById(videoId);
  if (video) {
    const [x, y, w, h] = inputs();
    x.max = w.max = String(video.width);
    y.max = h.max = String(video.height);
  }
  if (!videoId) return;
  try {
    const image = await getFrame(videoId, 0);
    if (box.videoId === videoId) { box.image = image; draw(); }
  } catch (error) {
    $("init-mode").textContent = `The first frame could not be loaded: ${error.detail}`;
  }
}

export function draw() {
  const video = videoById(box.videoId) || { width: 320, height: 240 };
  const { w, h, scale } = fitCanvas(canvas(), video.width, video.height, 340);
  const ctx = canvas().getContext("2d");
  ctx.fillStyle = "#1c1f24";
  ctx.fillRect(0, 0, w, h);
  if (box.image) ctx.drawImage(box.image, 0, 0, w, h);
  else {
    ctx.fillStyle = "#9aa3ad";
    ctx.font = `${Math.round(14 * dpr())}px sans-serif`;
    ctx.fillText(box.videoId ? "loading the first frame…" : "choose a video", 12, 24 * dpr());
  }
  const b = box.xywh;
  if (b && b[2] > 0 && b[3] > 0) {
    ctx.save();
    ctx.fillStyle = "rgba(0, 0, 0, 0.45)";  // dim everything but the box
    ctx.beginPath();
    ctx.rect(0, 0, w, h);
    ctx.rect(b[0] * scale, b[1] * scale, b[2] * scale, b[3] * scale);
    ctx.fill("evenodd");
    ctx.strokeStyle = PALETTE[0];
    ctx.lineWidth = Math.max(2, Math.round(scale));
    ctx.strokeRect(b[0] * scale, b[1] * scale, b[2] * scale, b[3] * scale);
    ctx.restore();
  }
}

function setBox(xywh, { fromInputs = false } = {}) {
  box.xywh = xywh;
  if (!fromInputs) inputs().forEach((input, i) => { input.value = xywh ? String(Math.round(xywh[i])) : ""; });
  updateMode();
  draw();
}

/** The typed box: null when all four fields are empty, NaN for an empty one of them. */
export function readBox() {
  const values = inputs().map((input) => input.value.trim());
  if (values.every((v) => v === "")) return null;
  return values.map((v) => (v === "" ? NaN : Number(v)));
}

export function markInvalid(invalid) {
  inputs().forEach((input) => {
    if (invalid) input.setAttribute("aria-invalid", "true");
    else input.removeAttribute("aria-invalid");
  });
}

function updateMode() {
  const b = readBox();
  const node = $("init-mode");
  if (!b) node.textContent = "Mode: detect and track every moving object.";
  else if (b.some((v) => !Number.isFinite(v))) node.textContent = "Fill in all four of x, y, w, h (or clear them).";
  else node.textContent = `Mode: track one object from the box [${b.map((v) => Math.round(v)).join(", ")}].`;
}

function pointOf(event) {
  const rect = canvas().getBoundingClientRect();
  const video = videoById(box.videoId);
  if (!video || rect.width === 0) return null;
  const x = ((event.clientX - rect.left) / rect.width) * video.width;
  const y = ((event.clientY - rect.top) / rect.height) * video.height;
  return [Math.min(video.width, Math.max(0, x)), Math.min(video.height, Math.max(0, y))];
}

export function initInitBox() {
  inputs().forEach((input) => input.addEventListener("input", () => {
    const b = readBox();
    setBox(b && b.every(Number.isFinite) ? b : null, { fromInputs: true });
  }));
  $("init-clear").addEventListener("click", () => setBox(null));
  const c = canvas();
  c.addEventListener("pointerdown", (event) => {
    const p = pointOf(event);
    if (!p) return;
    c.setPointerCapture(event.pointerId);
    box.dragFrom = p;
    event.preventDefault();
  });
  c.addEventListener("pointermove", (event) => {
    if (!box.dragFrom) return;
    const p = pointOf(event);
    if (!p) return;
    const [x0, y0] = box.dragFrom;
    setBox([Math.min(x0, p[0]), Math.min(y0, p[1]), Math.abs(p[0] - x0), Math.abs(p[1] - y0)]);
  });
  const end = (event) => {
    if (!box.dragFrom) return;
    box.dragFrom = null;
    if (c.hasPointerCapture(event.pointerId)) c.releasePointerCapture(event.pointerId);
    const b = box.xywh;
    if (b && (Math.round(b[2]) < 2 || Math.round(b[3]) < 2)) setBox(null);  // a click, not a drag
    else if (b) setBox(b.map((v) => Math.round(v)));
  };
  c.addEventListener("pointerup", end);
  c.addEventListener("pointercancel", end);
  draw();
}
