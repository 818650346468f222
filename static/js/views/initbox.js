// The optional initial box (root: #init-box, part of the job form): drawn with the mouse (or a
// finger) on the chosen video's first frame, or typed as x, y, w, h; the two stay in step
// through the store's form.box.

import { setBox } from "../actions.js";
import { changed, getState, subscribe, videoById } from "../store.js";
import { PALETTE, dpr, fitCanvas } from "../util.js";

export function mountInitBox(root) {
  const q = (id) => root.querySelector(`#${id}`);
  const canvas = q("init-canvas");
  const inputs = ["init-x", "init-y", "init-w", "init-h"].map(q);
  let dragFrom = null;  // the gesture's first point, while the pointer is down

  const readInputs = () => {
    const values = inputs.map((input) => input.value.trim());
    if (values.every((v) => v === "")) return null;
    return values.map((v) => (v === "" ? NaN : Number(v)));
  };
  inputs.forEach((input) => input.addEventListener("input", () => setBox(readInputs())));
  q("init-clear").addEventListener("click", () => setBox(null));

  const pointOf = (event) => {
    const rect = canvas.getBoundingClientRect();
    const video = videoById(getState(), getState().form.videoId);
    if (!video || rect.width === 0) return null;
    const x = ((event.clientX - rect.left) / rect.width) * video.width;
    const y = ((event.clientY - rect.top) / rect.height) * video.height;
    return [Math.min(video.width, Math.max(0, x)), Math.min(video.height, Math.max(0, y))];
  };
  canvas.addEventListener("pointerdown", (event) => {
    const point = pointOf(event);
    if (!point) return;
    canvas.setPointerCapture(event.pointerId);
    dragFrom = point;
    event.preventDefault();
  });
  canvas.addEventListener("pointermove", (event) => {
    if (!dragFrom) return;
    const point = pointOf(event);
    if (!point) return;
    const [x0, y0] = dragFrom;
    setBox([Math.min(x0, point[0]), Math.min(y0, point[1]), Math.abs(point[0] - x0), Math.abs(point[1] - y0)].map(Math.round));
  });
  const end = (event) => {
    if (!dragFrom) return;
    dragFrom = null;
    if (canvas.hasPointerCapture(event.pointerId)) canvas.releasePointerCapture(event.pointerId);
    const b = getState().form.box;
    if (b && (b[2] < 2 || b[3] < 2)) setBox(null);  // a click, not a drag
  };
  canvas.addEventListener("pointerup", end);
  canvas.addEventListener("pointercancel", end);
  window.addEventListener("resize", () => draw(getState()));

  function draw(s) {
    const f = s.form;
    const video = videoById(s, f.videoId) || { width: 320, height: 240 };
    const { w, h, scale } = fitCanvas(canvas, video.width, video.height, 340);
    const ctx = canvas.getContext("2d");
    ctx.fillStyle = "#1c1f24";
    ctx.fillRect(0, 0, w, h);
    if (f.image) ctx.drawImage(f.image, 0, 0, w, h);
    else {
      ctx.fillStyle = "#9aa3ad";
      ctx.font = `${Math.round(14 * dpr())}px sans-serif`;
      ctx.fillText(f.videoId ? "loading the first frame…" : "choose a video", 12, 24 * dpr());
    }
    const b = f.box;
    if (b && b.every(Number.isFinite) && b[2] > 0 && b[3] > 0) {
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

  subscribe((s, p) => {
    if (!changed(s, p, (x) => x, "form", "videos", "videoMeta")) return;
    const f = s.form;
    const video = videoById(s, f.videoId);
    if (video) {
      inputs[0].max = inputs[2].max = String(video.width);
      inputs[1].max = inputs[3].max = String(video.height);
    }
    const typed = readInputs();
    const same = (a, b) => (a === null && b === null) ||
      (a && b && a.every((v, i) => v === b[i] || (Number.isNaN(v) && Number.isNaN(b[i]))));
    if (!same(typed, f.box)) {
      inputs.forEach((input, i) => {
        input.value = f.box && Number.isFinite(f.box[i]) ? String(Math.round(f.box[i])) : "";
      });
    }
    inputs.forEach((input) => {
      if (f.boxInvalid) input.setAttribute("aria-invalid", "true");
      else input.removeAttribute("aria-invalid");
    });
    const b = f.box;
    q("init-mode").textContent = f.imageError ? f.imageError
      : !b ? "Mode: detect and track every moving object."
        : b.some((v) => !Number.isFinite(v)) ? "Fill in all four of x, y, w, h (or clear them)."
          : `Mode: track one object from the box [${b.map((v) => Math.round(v)).join(", ")}].`;
    draw(s);
  });
}
