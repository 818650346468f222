// The selected track's panel: its first and last frame, frames lost, mean and minimum
// fitness, and its fitness curve with the `fitness_threshold` line.

import { drawFitnessPlot } from "./plots.js";
import { $, el, fmt, trackColour } from "./util.js";

/**
 * Statistics of track `id` in a results document. first/last: its first and last frame in
 * the document (tracked or lost); lost: frames between them where it is lost or absent;
 * fitness over its tracked frames except its first (there the window is scored against
 * the model taken from it). null when the track is not in the document.
 */
export function trackStats(doc, id) {
  let first = null;
  let last = null;
  let tracked = 0;
  const fitness = [];
  for (const frame of doc.frames) {
    const t = frame.tracks.find((x) => x.id === id);
    if (!t) continue;
    if (first === null) first = frame.frame;
    else if (t.state === "tracked" && Number.isFinite(t.fitness)) fitness.push(t.fitness);
    last = frame.frame;
    if (t.state === "tracked") tracked += 1;
  }
  if (first === null) return null;
  const mean = fitness.length ? fitness.reduce((a, b) => a + b, 0) / fitness.length : NaN;
  const min = fitness.length ? Math.min(...fitness) : NaN;
  return { id, first, last, tracked, lost: last - first + 1 - tracked, mean, min };
}

/** The parameters in force at `frame`: the first set with every later change up to it. */
export function paramsAt(doc, frame) {
  const params = { ...(doc.params || {}) };
  for (const change of doc.param_changes || []) {
    if (change.frame <= frame) Object.assign(params, change.params);
  }
  return params;
}

/** opts: {doc, series, id, frames, current} */
export function renderTrackPanel({ doc, series, id, frames, current }) {
  const stats = doc && id !== null ? trackStats(doc, id) : null;
  const box = $("track-stats");
  const title = $("track-panel-title");
  if (!stats) {
    title.textContent = "Track";
    box.replaceChildren(el("p", { class: "hint", text: doc ? "Select a track: click its row in the timeline or its legend entry, or use Up / Down." : "No results yet." }));
    drawFitnessPlot($("track-fitness"), { series: null, frames, current, message: "no track selected" });
    return null;
  }
  title.replaceChildren(el("span", { class: "swatch", style: `background:${trackColour(id)}`, "aria-hidden": "true" }), ` Track ${id}`);
  const item = (name, value, key) => [el("dt", { text: name }), el("dd", { text: value, "data-stat": key })];
  box.replaceChildren(el("dl", { class: "stats" },
    ...item("first frame", String(stats.first), "first"),
    ...item("last frame", String(stats.last), "last"),
    ...item("frames lost", String(stats.lost), "lost"),
    ...item("mean fitness", fmt(stats.mean, 3), "mean"),
    ...item("min fitness", fmt(stats.min, 3), "min")));
  const points = (series && series.get(id)) || [];
  const values = points.slice(1).filter((p) => p.state === "tracked").map((p) => p.fitness).sort((a, b) => a - b);
  const top = values.length ? values[Math.floor(0.97 * (values.length - 1))] : 0;
  drawFitnessPlot($("track-fitness"), {
    series: new Map([[id, points]]), top, frames, current,
    threshold: paramsAt(doc, current).fitness_threshold,
  });
  return stats;
}
