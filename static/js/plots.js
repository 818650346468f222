// The results' two small plots, drawn on canvases by hand (no charting library):
// each track's fitness over the frames, and the path of each track's box centre.

import { dpr, fitCanvas, trackColour } from "./util.js";

const PLOT_MAX_HEIGHT_PX = 260;

/**
 * Per-track series from a results document: Map id -> [{frame, box, fitness, state}], and
 * the fitness plot's top: a high percentile, not the maximum, and leaving out each track's
 * first frame, where its window is scored against itself (a huge fitness).
 */
export function trackSeries(doc) {
  const series = new Map();
  const values = [];
  for (const frame of doc.frames) {
    for (const t of frame.tracks) {
      if (!series.has(t.id)) series.set(t.id, []);
      else if (Number.isFinite(t.fitness)) values.push(t.fitness);
      series.get(t.id).push({ frame: frame.frame, box: t.box, fitness: t.fitness, state: t.state });
    }
  }
  values.sort((a, b) => a - b);
  const top = values.length ? values[Math.floor(0.97 * (values.length - 1))] : 0;
  return { series, top };
}

function begin(canvas, aspectW, aspectH) {
  const { w, h } = fitCanvas(canvas, aspectW, aspectH, PLOT_MAX_HEIGHT_PX);
  const ctx = canvas.getContext("2d");
  ctx.fillStyle = "#15181d";
  ctx.fillRect(0, 0, w, h);
  return { ctx, w, h, d: dpr() };
}

const padding = (d) => ({ l: 38 * d, r: 8 * d, t: 10 * d, b: 22 * d });

/** The frame under clientX on the fitness plot (for click-to-seek). */
export function frameAtX(canvas, clientX, frames) {
  const rect = canvas.getBoundingClientRect();
  const pad = padding(dpr());
  const x = (clientX - rect.left) * (canvas.width / rect.width);
  return ((x - pad.l) / (canvas.width - pad.l - pad.r)) * Math.max(1, frames - 1);
}

/**
 * Fitness of each track against the frame number; lost stretches faint, the fitness
 * threshold dashed, values off the scale as small triangles at the top, `current` as a
 * vertical line. opts: {series, top, threshold, frames, current, message}
 */
export function drawFitnessPlot(canvas, { series, top, threshold, frames, current, message }) {
  const { ctx, w, h, d } = begin(canvas, 16, 9);
  const pad = padding(d);
  const n = Math.max(1, frames - 1);
  const yMax = Math.max(1, top || 0, Number.isFinite(threshold) ? threshold : 0) * 1.15;
  const X = (f) => pad.l + ((w - pad.l - pad.r) * f) / n;
  const Y = (v) => h - pad.b - ((h - pad.t - pad.b) * v) / yMax;
  ctx.font = `${Math.round(10 * d)}px system-ui, sans-serif`;
  ctx.fillStyle = "#9aa3ad";
  ctx.strokeStyle = "#3a4049";
  ctx.lineWidth = 1;
  for (let i = 0; i <= 4; i += 1) {
    const v = (yMax * i) / 4;
    ctx.beginPath(); ctx.moveTo(pad.l, Y(v)); ctx.lineTo(w - pad.r, Y(v)); ctx.stroke();
    ctx.fillText(v.toFixed(1), 4 * d, Y(v) + 3 * d);
  }
  for (let i = 0; i <= 4; i += 1) {
    const f = Math.round((n * i) / 4);
    ctx.fillText(String(f), Math.min(w - 24 * d, X(f) - 4 * d), h - 6 * d);
  }
  if (Number.isFinite(threshold)) {
    ctx.save();
    ctx.setLineDash([4 * d, 4 * d]);
    ctx.strokeStyle = "#8a929c";
    ctx.beginPath(); ctx.moveTo(pad.l, Y(threshold)); ctx.lineTo(w - pad.r, Y(threshold)); ctx.stroke();
    ctx.restore();
  }
  if (series) {
    for (const [id, points] of series) {
      ctx.save();
      ctx.strokeStyle = ctx.fillStyle = trackColour(id);
      ctx.lineWidth = 1.5 * d;
      let prev = null;
      for (const p of points) {
        if (!Number.isFinite(p.fitness)) { prev = null; continue; }
        const value = Math.min(p.fitness, yMax);
        if (prev && p.frame === prev.frame + 1) {
          ctx.globalAlpha = p.state === "tracked" ? 1 : 0.35;
          ctx.beginPath(); ctx.moveTo(X(prev.frame), Y(prev.value)); ctx.lineTo(X(p.frame), Y(value)); ctx.stroke();
        }
        if (p.fitness > yMax) {  // off the scale: a small triangle at the top
          ctx.globalAlpha = 1;
          ctx.beginPath();
          ctx.moveTo(X(p.frame) - 4 * d, Y(yMax) + 6 * d);
          ctx.lineTo(X(p.frame) + 4 * d, Y(yMax) + 6 * d);
          ctx.lineTo(X(p.frame), Y(yMax));
          ctx.closePath(); ctx.fill();
        }
        prev = { frame: p.frame, value };
      }
      ctx.restore();
    }
  } else if (message) {
    ctx.fillText(message, pad.l + 8 * d, pad.t + 14 * d);
  }
  ctx.strokeStyle = "#e8ecf1";
  ctx.lineWidth = d;
  ctx.beginPath(); ctx.moveTo(X(current), pad.t); ctx.lineTo(X(current), h - pad.b); ctx.stroke();
}

/**
 * Each track's box centre in image coordinates over the current frame shown faintly;
 * a dot where each track is at `current`. opts: {series, video, image, current}
 */
export function drawPathPlot(canvas, { series, video, image, current }) {
  const v = video || { width: 16, height: 9 };
  const { ctx, w, h, d } = begin(canvas, v.width, v.height);
  const s = w / v.width;
  if (image) {
    ctx.globalAlpha = 0.3;
    ctx.drawImage(image, 0, 0, w, h);
    ctx.globalAlpha = 1;
  }
  if (!series) return;
  for (const [id, points] of series) {
    ctx.save();
    ctx.strokeStyle = ctx.fillStyle = trackColour(id);
    ctx.lineWidth = 1.5 * d;
    let prev = null;
    for (const p of points) {
      const cx = (p.box[0] + p.box[2] / 2) * s;
      const cy = (p.box[1] + p.box[3] / 2) * s;
      if (prev && p.frame === prev.frame + 1) {
        ctx.globalAlpha = p.state === "tracked" ? 1 : 0.3;
        ctx.beginPath(); ctx.moveTo(prev.cx, prev.cy); ctx.lineTo(cx, cy); ctx.stroke();
      }
      if (p.frame === current) {
        ctx.globalAlpha = 1;
        ctx.beginPath(); ctx.arc(cx, cy, 4 * d, 0, Math.PI * 2); ctx.fill();
      }
      prev = { frame: p.frame, cx, cy };
    }
    ctx.restore();
  }
}
