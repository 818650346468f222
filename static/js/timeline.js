// The timeline of track lifetimes: one row per track, each frame a cell; tracked stretches
// solid in the track's colour, lost ones hatched and faint; a tick at the top wherever the
// parameters were changed (`param_changes[].frame`); the play head as a vertical line.
// Geometry is in CSS pixels and published on the canvas (data-x0, data-x1, data-frames,
// data-row-top, data-row-height) so that a click can be mapped back exactly.

import { dpr, trackColour } from "./util.js";

export const GUTTER_PX = 46;     // left: the track ids
export const RIGHT_PX = 8;
export const MARKS_PX = 14;      // top: parameter-change ticks
export const ROW_PX = 18;
export const AXIS_PX = 18;       // bottom: frame numbers

/**
 * Per-track runs of consecutive frames in one state: Map id -> [{start, end, state}], with
 * `end` inclusive; frames where a track is absent split its runs.
 */
export function trackRuns(doc) {
  const runs = new Map();
  for (const frame of doc.frames) {
    for (const t of frame.tracks) {
      if (!runs.has(t.id)) runs.set(t.id, []);
      const list = runs.get(t.id);
      const last = list[list.length - 1];
      if (last && last.end === frame.frame - 1 && last.state === t.state) last.end = frame.frame;
      else list.push({ start: frame.frame, end: frame.frame, state: t.state });
    }
  }
  return new Map([...runs.entries()].sort((a, b) => a[0] - b[0]));
}

/** The layout for `rows` tracks on a canvas `cssWidth` wide. */
export function timelineLayout(cssWidth, rows, frames) {
  const x0 = GUTTER_PX;
  const x1 = Math.max(x0 + 10, cssWidth - RIGHT_PX);
  return { x0, x1, frames: Math.max(1, frames), rowTop: MARKS_PX, rowH: ROW_PX,
           height: MARKS_PX + Math.max(1, rows) * ROW_PX + AXIS_PX };
}

/** The frame under a point `x` CSS pixels from the canvas's left edge. */
export function frameAtTimelineX(layout, x) {
  const cell = (layout.x1 - layout.x0) / layout.frames;
  return Math.max(0, Math.min(layout.frames - 1, Math.floor((x - layout.x0) / cell)));
}

/** The row (0-based) under a point `y` CSS pixels from the top, or -1 outside the rows. */
export function rowAtTimelineY(layout, y, rows) {
  const row = Math.floor((y - layout.rowTop) / layout.rowH);
  return row >= 0 && row < rows ? row : -1;
}

/**
 * opts: {runs (Map from trackRuns), frames, current, selected, markers: [frame], message}
 * Returns the layout used.
 */
export function drawTimeline(canvas, { runs, frames, current, selected, markers = [], message = "" }) {
  const ids = runs ? [...runs.keys()] : [];
  const cssW = canvas.parentElement.clientWidth || 320;
  const layout = timelineLayout(cssW, ids.length, frames);
  const d = dpr();
  canvas.style.width = `${cssW}px`;
  canvas.style.height = `${layout.height}px`;
  const w = Math.round(cssW * d);
  const h = Math.round(layout.height * d);
  if (canvas.width !== w) canvas.width = w;
  if (canvas.height !== h) canvas.height = h;
  Object.assign(canvas.dataset, { x0: layout.x0, x1: layout.x1, frames: layout.frames,
                                  rowTop: layout.rowTop, rowHeight: layout.rowH });
  const ctx = canvas.getContext("2d");
  ctx.setTransform(d, 0, 0, d, 0, 0);
  ctx.fillStyle = "#15181d";
  ctx.fillRect(0, 0, cssW, layout.height);
  const cell = (layout.x1 - layout.x0) / layout.frames;
  const X = (f) => layout.x0 + f * cell;
  ctx.font = "11px system-ui, sans-serif";
  ctx.textBaseline = "middle";

  ids.forEach((id, row) => {
    const top = layout.rowTop + row * layout.rowH;
    if (id === selected) {
      ctx.fillStyle = "#26303c";
      ctx.fillRect(0, top, cssW, layout.rowH);
    }
    ctx.fillStyle = id === selected ? "#ffffff" : "#a3acb7";
    ctx.fillText(`id ${id}`, 6, top + layout.rowH / 2);
    const colour = trackColour(id);
    for (const run of runs.get(id)) {
      const x = X(run.start);
      const width = Math.max(1, X(run.end + 1) - x);
      if (run.state === "tracked") {
        ctx.fillStyle = colour;
        ctx.fillRect(x, top + 3, width, layout.rowH - 6);
      } else {  // lost: a faint outline with diagonal hatching
        ctx.save();
        ctx.beginPath();
        ctx.rect(x, top + 5, width, layout.rowH - 10);
        ctx.clip();
        ctx.globalAlpha = 0.55;
        ctx.strokeStyle = colour;
        ctx.lineWidth = 1;
        for (let hx = x - layout.rowH; hx < x + width; hx += 5) {
          ctx.beginPath(); ctx.moveTo(hx, top + layout.rowH - 5); ctx.lineTo(hx + layout.rowH - 10, top + 5); ctx.stroke();
        }
        ctx.strokeRect(x + 0.5, top + 5.5, width - 1, layout.rowH - 11);
        ctx.restore();
      }
    }
  });
  if (!ids.length && message) {
    ctx.fillStyle = "#a3acb7";
    ctx.fillText(message, layout.x0 + 6, layout.rowTop + layout.rowH / 2);
  }

  // Parameter changes: a tick on top and a faint line through the rows.
  const bottom = layout.rowTop + Math.max(1, ids.length) * layout.rowH;
  for (const frame of markers) {
    const x = X(frame) + cell / 2;
    ctx.fillStyle = "#ffd54a";
    ctx.beginPath(); ctx.moveTo(x - 4, 2); ctx.lineTo(x + 4, 2); ctx.lineTo(x, MARKS_PX - 3); ctx.closePath(); ctx.fill();
    ctx.save();
    ctx.globalAlpha = 0.35;
    ctx.strokeStyle = "#ffd54a";
    ctx.setLineDash([2, 3]);
    ctx.beginPath(); ctx.moveTo(x, MARKS_PX - 3); ctx.lineTo(x, bottom); ctx.stroke();
    ctx.restore();
  }

  // Frame axis.
  ctx.fillStyle = "#9aa3ad";
  ctx.textBaseline = "alphabetic";
  const n = layout.frames;
  for (let i = 0; i <= 4; i += 1) {
    const f = Math.round(((n - 1) * i) / 4);
    const text = String(f);
    const tx = Math.min(cssW - ctx.measureText(text).width - 2, Math.max(layout.x0, X(f) + cell / 2 - ctx.measureText(text).width / 2));
    ctx.fillText(text, tx, layout.height - 5);
  }
  // In words, for screen readers (and tests).
  const words = ids.map((id) => `track ${id}: ${runs.get(id).map((r) => `${r.state} ${r.start}–${r.end}`).join(", ")}`);
  if (markers.length) words.push(`parameters changed at frame ${markers.join(", ")}`);
  canvas.setAttribute("aria-label", `Timeline of ${layout.frames} frames. ${words.join("; ") || message}`);
  // The play head.
  const px = X(current) + cell / 2;
  ctx.strokeStyle = "#e8ecf1";
  ctx.lineWidth = 1.5;
  ctx.beginPath(); ctx.moveTo(px, MARKS_PX - 2); ctx.lineTo(px, bottom); ctx.stroke();
  return layout;
}
