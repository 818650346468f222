// The frame with its boxes, the scrubber, the player's buttons and the review keys (root:
// #player). Tracked boxes solid, lost ones dashed and faint, the selected track thicker, a
// correction's new boxes white. The canvas publishes what it shows for tests and tools:
// data-frame (the frame whose picture is drawn, 0-based), data-scale (canvas pixels per
// video pixel), data-hidden (boxes below the fitness filter), data-fps (the rate the player
// plays at) and data-play-stats (JSON of the last play: frames drawn, fps, stalls...).

import * as correct from "../correct.js";
import * as review from "../review.js";
import { changed, reviewFrameCount, reviewVideo, subscribe } from "../store.js";
import { dpr, fitCanvas, trackColour } from "../util.js";

export function mountFrame(root) {
  const q = (id) => root.querySelector(`#${id}`);
  const canvas = q("frame-canvas");
  const slider = q("frame-slider");
  const number = q("frame-number");
  let size = null;      // {w, h, scale} of the canvas, refitted on resize or a new video
  let sizeKey = "";
  let last = null;      // the state last rendered, for the event handlers

  slider.addEventListener("input", () => review.seek(Number(slider.value)));
  q("frame-prev").addEventListener("click", () => review.step(-1));
  q("frame-next").addEventListener("click", () => review.step(1));
  q("frame-back10").addEventListener("click", () => review.step(-10));
  q("frame-fwd10").addEventListener("click", () => review.step(10));
  q("play-toggle").addEventListener("click", () => review.togglePlay());
  const go = () => { if (number.value.trim() !== "" && Number.isFinite(Number(number.value))) review.seek(Number(number.value)); };
  number.addEventListener("change", go);
  number.addEventListener("keydown", (event) => { if (event.key === "Enter") { event.preventDefault(); go(); } });
  window.addEventListener("resize", () => { sizeKey = ""; if (last) draw(last); });
  document.addEventListener("keydown", (event) => onKey(event, last));

  // Drawing a correction's box on the frame.
  const pointOf = (event) => {
    const rect = canvas.getBoundingClientRect();
    const v = last && reviewVideo(last);
    if (!v || rect.width === 0) return null;
    const x = ((event.clientX - rect.left) / rect.width) * v.width;
    const y = ((event.clientY - rect.top) / rect.height) * v.height;
    return [Math.min(v.width, Math.max(0, x)), Math.min(v.height, Math.max(0, y))];
  };
  canvas.addEventListener("pointerdown", (event) => {
    if (!last || !last.drawing) return;
    const p = pointOf(event);
    if (!p) return;
    canvas.setPointerCapture(event.pointerId);
    correct.dragStart(p);
    event.preventDefault();
  });
  canvas.addEventListener("pointermove", (event) => {
    if (!last || !last.drawing || !last.drawing.from) return;
    const p = pointOf(event);
    if (p) correct.dragMove(p);
  });
  const end = (event) => {
    if (canvas.hasPointerCapture(event.pointerId)) canvas.releasePointerCapture(event.pointerId);
    if (event.type === "pointerup" || event.type === "pointercancel") {
      const p = pointOf(event);
      if (p && last && last.drawing && last.drawing.from) correct.dragMove(p);
      correct.dragEnd();
    }
  };
  canvas.addEventListener("pointerup", end);
  canvas.addEventListener("pointercancel", end);

  function draw(s) {
    const r = s.review;
    const v = reviewVideo(s);
    if (!v) return;
    const key = `${v.width}x${v.height}@${window.innerWidth}x${window.innerHeight}`;
    if (key !== sizeKey) {
      size = fitCanvas(canvas, v.width, v.height, Math.max(240, window.innerHeight * 0.62));
      sizeKey = key;
    }
    const { w, h, scale } = size;
    const ctx = canvas.getContext("2d");
    if (r.image) ctx.drawImage(r.image, 0, 0, w, h);
    else { ctx.fillStyle = "#111"; ctx.fillRect(0, 0, w, h); }
    const index = r.imageIndex;
    const frame = frameOf(r.shown, index);
    const d = dpr();
    const line = Math.max(2, Math.round(2 * d));
    const described = [];
    let hidden = 0;
    // Lost boxes first, so that a tracked box is never drawn under a faint one.
    const tracks = [...(frame ? frame.tracks : [])].sort((a, b) => (a.state === "tracked") - (b.state === "tracked"));
    for (const t of tracks) {
      const lost = t.state !== "tracked";
      if (lost && !r.showLost) continue;
      if (r.minFitness > 0 && !(Number.isFinite(t.fitness) && t.fitness >= r.minFitness)) { hidden += 1; continue; }
      strokeBox(ctx, t, { scale, d, w, colour: trackColour(t.id), lost, width: t.id === r.selected ? line * 2 : line,
                          dash: lost ? [6 * d, 5 * d] : null, label: r.showIds ? `${t.id}${lost ? " lost" : ""}` : "" });
      described.push(`track ${t.id} ${t.state} at ${boxWords(t.box)}`);
    }
    for (const t of correct.overlayAt(s.correction, index)) {
      const lost = t.state !== "tracked";
      strokeBox(ctx, t, { scale, d, w, colour: "#ffffff", lost, width: line, dash: lost ? [6 * d, 5 * d] : null, label: `${t.id} new` });
      described.push(`new track ${t.id} ${t.state} at ${boxWords(t.box)}`);
    }
    const drawn = correct.drawnBox(s);
    if (drawn) strokeBox(ctx, { box: drawn }, { scale, d, w, colour: "#ffffff", lost: false, width: line, dash: [4 * d, 3 * d], label: "" });
    canvas.dataset.frame = String(index);
    canvas.dataset.scale = String(scale);
    canvas.dataset.hidden = String(hidden);
    canvas.setAttribute("aria-label", `Frame ${index}: ${described.length ? described.join("; ") : "no boxes"}` +
      (hidden ? `; ${hidden} below the fitness filter` : ""));
  }

  subscribe((s, p) => {
    last = s;
    const r = s.review;
    if (!r.jobId) return;
    const count = reviewFrameCount(s);
    const v = reviewVideo(s);
    if (!p || r.frame !== p.review.frame || count !== reviewFrameCount(p)) {
      slider.max = String(count - 1);
      number.max = String(count - 1);
      slider.value = String(r.frame);
      const label = `frame ${r.frame} / ${count - 1}`;
      q("frame-label").textContent = label;
      slider.setAttribute("aria-valuetext", label);
      if (document.activeElement !== number) number.value = String(r.frame);
      q("frame-prev").disabled = r.frame <= 0;
      q("frame-next").disabled = r.frame >= count - 1;
    }
    if (changed(s, p, (x) => x.review, "playing")) {
      const button = q("play-toggle");
      button.textContent = r.playing ? "❚❚ Pause" : "▶ Play";
      button.setAttribute("aria-pressed", r.playing ? "true" : "false");
      canvas.dataset.playing = r.playing ? "1" : "0";
    }
    if (v) canvas.dataset.fps = String(v.fps || 0);
    if (changed(s, p, (x) => x, "playStats") && s.playStats) canvas.dataset.playStats = JSON.stringify(s.playStats);
    canvas.classList.toggle("drawing", Boolean(s.drawing));
    const redraw = !p || changed(s, p, (x) => x.review, "imageIndex", "image", "shown", "selected", "minFitness", "showLost", "showIds", "jobId") ||
      changed(s, p, (x) => x, "correction", "drawing") || (v && reviewVideo(p) && (v.width !== reviewVideo(p).width || v.height !== reviewVideo(p).height));
    if (redraw) draw(s);
  });
}

const frameCache = new WeakMap();  // shown document -> Map frame -> its entry

function frameOf(shown, index) {
  if (!shown) return null;
  let byFrame = frameCache.get(shown);
  if (!byFrame) {
    byFrame = new Map(shown.frames.map((f) => [f.frame, f]));
    frameCache.set(shown, byFrame);
  }
  return byFrame.get(index) || null;
}

function boxWords(box) {
  const [x, y, w, h] = box.map(Math.round);
  return `x ${x}, y ${y}, ${w} by ${h}`;
}

function strokeBox(ctx, t, { scale, d, w, colour, lost, width, dash, label }) {
  const [x, y, bw, bh] = t.box.map((c) => c * scale);
  ctx.save();
  ctx.strokeStyle = colour;
  ctx.lineWidth = width;
  if (lost) ctx.globalAlpha = 0.45;
  if (dash) ctx.setLineDash(dash);
  ctx.strokeRect(x, y, bw, bh);
  if (label) {
    ctx.setLineDash([]);
    ctx.font = `bold ${Math.round(12 * d)}px system-ui, sans-serif`;
    const tw = ctx.measureText(label).width + 6 * d;
    const th = 16 * d;
    const lx = Math.min(Math.max(0, x), w - tw);
    const ly = y - th >= 0 ? y - th : Math.max(0, y) + width;  // above the box, or inside at the top edge
    ctx.fillStyle = colour;
    ctx.fillRect(lx, ly, tw, th);
    ctx.fillStyle = "#000";
    ctx.fillText(label, lx + 3 * d, ly + 12 * d);
  }
  ctx.restore();
}

/** The keys of a video review tool (CVAT's among them). */
function onKey(event, s) {
  if (!s || !s.review.jobId || event.altKey || event.ctrlKey || event.metaKey) return;
  const target = event.target;
  if (target && target.closest && target.closest("input, select, textarea, [contenteditable]")) return;
  const key = event.key;
  const stepBy = event.shiftKey ? 10 : 1;
  if (key === " " || key === "Spacebar") {
    if (target && target.closest && target.closest("button, a, summary")) return;  // they take Space themselves
    event.preventDefault();
    review.togglePlay();
  } else if (["ArrowLeft", "ArrowRight", "d", "f", "D", "F"].includes(key)) {
    event.preventDefault();
    const back = key === "ArrowLeft" || key.toLowerCase() === "d";
    review.step(back ? -stepBy : stepBy);
  } else if (key === "Home" || key === "End") {
    event.preventDefault();
    review.seekEdge(key === "End");
  } else if (key === "ArrowUp" || key === "ArrowDown") {
    if (!review.trackIds(s.review.shown).length) return;
    event.preventDefault();
    review.selectAdjacent(key === "ArrowDown" ? 1 : -1);
  }
}
