// The tracks of the open results (root: #tracks): the timeline (timeline.js), the legend,
// the selected track's panel, the fitness and path plots (plots.js), and "open in viewer at
// this frame". While playing, the plots follow at a lower rate: the frame itself comes first.

import * as review from "../review.js";
import { drawFitnessPlot, drawPathPlot, frameAtX, trackSeries } from "../plots.js";
import { changed, getState, reviewFrameCount, reviewVideo, subscribe } from "../store.js";
import { drawTimeline, frameAtTimelineX, rowAtTimelineY, timelineLayout, trackRuns } from "../timeline.js";
import { paramsAt, trackStats } from "../trackpanel.js";
import { ACTIVE, el, fmt, showMessage, trackColour } from "../util.js";

const PLAY_PLOTS_MS = 150;
const derived = new WeakMap();  // shown document -> {series, top, runs}

/** The series, fitness scale and runs of a results document (computed once per document). */
export function derive(shown) {
  if (!shown) return { series: null, top: 0, runs: null };
  let d = derived.get(shown);
  if (!d) {
    d = { ...trackSeries(shown), runs: trackRuns(shown) };
    derived.set(shown, d);
  }
  return d;
}

export function mountTracks(root) {
  const q = (id) => root.querySelector(`#${id}`);
  const timeline = q("timeline");
  const plot = q("fitness-plot");
  let plotsAt = 0;
  let sized = 0;   // bumped on resize

  q("open-in-viewer").addEventListener("click", () => review.openInViewer());
  window.addEventListener("resize", () => { sized += 1; render(getState(), null); });

  let dragging = false;
  const plotFrame = (event) => Math.round(frameAtX(plot, event.clientX, reviewFrameCount(getState())));
  plot.addEventListener("pointerdown", (event) => {
    dragging = true;
    plot.setPointerCapture(event.pointerId);
    review.seek(plotFrame(event));
  });
  plot.addEventListener("pointermove", (event) => { if (dragging) review.seek(plotFrame(event)); });
  plot.addEventListener("pointerup", () => { dragging = false; });

  // The timeline: click (or drag) to seek; a click on a row selects its track.
  let scrubbing = false;
  const at = (event) => {
    const s = getState();
    const ids = review.trackIds(s.review.shown);
    const rect = timeline.getBoundingClientRect();
    const layout = timelineLayout(rect.width, ids.length, reviewFrameCount(s));
    const row = rowAtTimelineY(layout, event.clientY - rect.top, ids.length);
    return { frame: frameAtTimelineX(layout, event.clientX - rect.left), id: row >= 0 ? ids[row] : null };
  };
  timeline.addEventListener("pointerdown", (event) => {
    scrubbing = true;
    timeline.setPointerCapture(event.pointerId);
    const { frame, id } = at(event);
    review.seek(frame);
    if (id !== null) review.selectTrack(id);
  });
  timeline.addEventListener("pointermove", (event) => { if (scrubbing) review.seek(at(event).frame); });
  timeline.addEventListener("pointerup", () => { scrubbing = false; });

  let lastSized = -1;
  function render(s, p) {
    const r = s.review;
    if (!r.jobId) return;
    const job = s.jobs.get(r.jobId);
    const live = job && ACTIVE.has(job.status);
    const { series, top, runs } = derive(r.shown);
    const frames = reviewFrameCount(s);
    const docChanged = changed(s, p, (x) => x.review, "shown", "selected", "jobId") || lastSized !== sized;
    if (docChanged) {
      renderLegend(q("track-legend"), r.shown, r.selected);
      renderStats(q("track-panel-title"), q("track-stats"), r.shown, r.selected);
    }
    const now = performance.now();
    const moved = changed(s, p, (x) => x.review, "frame", "playing", "image");
    if (docChanged || (moved && (!r.playing || now - plotsAt >= PLAY_PLOTS_MS))) {
      plotsAt = now;
      lastSized = sized;
      drawTimeline(timeline, {
        runs, frames, current: r.frame, selected: r.selected,
        markers: (r.shown ? r.shown.param_changes || [] : []).slice(1).map((c) => c.frame),
        message: r.shown ? "no tracks" : (live ? "tracks appear as the job runs" : "no results"),
      });
      drawFitnessPlot(plot, {
        series, top, frames, current: r.frame,
        threshold: r.doc && r.doc.params ? r.doc.params.fitness_threshold : undefined,
        message: live ? "fitness appears as the results come in" : "no results",
      });
      drawPathPlot(q("path-plot"), { series, video: reviewVideo(s), image: r.image, current: r.frame });
      drawTrackFitness(q("track-fitness"), r.shown, series, r.selected, frames, r.frame);
    }
    if (changed(s, p, (x) => x, "viewer") || docChanged) {
      const button = q("open-in-viewer");
      button.disabled = !s.viewer.enabled || !r.doc;
      button.title = s.viewer.enabled ? "" : "The live viewer is not running on this server (started with --no-viewer).";
    }
    if (changed(s, p, (x) => x, "replayMessage")) showMessage(q("viewer-replay-message"), s.replayMessage);
  }
  subscribe(render);
}

function renderLegend(list, doc, selected) {
  const items = (doc ? doc.tracks : []).map((t) => el("li", { "data-track-id": t.id, class: t.id === selected ? "selected" : "" },
    el("span", { class: "swatch", style: `background:${trackColour(t.id)}`, "aria-hidden": "true" }),
    el("button", { type: "button", class: "link-button", text: `id ${t.id}: frames ${t.first_frame}–${t.last_frame}`,
                   "aria-label": `Select track ${t.id}`, onclick: () => review.selectTrack(t.id, { seekInto: true }) }),
    el("button", { type: "button", class: "link-button", text: "go to start",
                   "aria-label": `Go to the first frame of track ${t.id}`,
                   onclick: () => { review.selectTrack(t.id); review.seek(t.first_frame); } })));
  if (doc && !items.length) items.push(el("li", { text: "No tracks were found in this clip." }));
  list.replaceChildren(...items);
}

function renderStats(title, box, doc, id) {
  const stats = doc && id !== null ? trackStats(doc, id) : null;
  if (!stats) {
    title.textContent = "Track";
    box.replaceChildren(el("p", { class: "hint", text: doc ? "Select a track: click its row in the timeline or its legend entry, or use Up / Down." : "No results yet." }));
    return;
  }
  title.replaceChildren(el("span", { class: "swatch", style: `background:${trackColour(id)}`, "aria-hidden": "true" }), ` Track ${id}`);
  const item = (name, value, key) => [el("dt", { text: name }), el("dd", { text: value, "data-stat": key })];
  box.replaceChildren(el("dl", { class: "stats" },
    ...item("first frame", String(stats.first), "first"),
    ...item("last frame", String(stats.last), "last"),
    ...item("frames lost", String(stats.lost), "lost"),
    ...item("mean fitness", fmt(stats.mean, 3), "mean"),
    ...item("min fitness", fmt(stats.min, 3), "min")));
}

function drawTrackFitness(canvas, doc, series, id, frames, current) {
  const points = (series && id !== null && series.get(id)) || null;
  if (!doc || !points) {
    drawFitnessPlot(canvas, { series: null, frames, current, message: "no track selected" });
    return;
  }
  const values = points.slice(1).filter((pt) => pt.state === "tracked").map((pt) => pt.fitness).sort((a, b) => a - b);
  const top = values.length ? values[Math.floor(0.97 * (values.length - 1))] : 0;
  drawFitnessPlot(canvas, { series: new Map([[id, points]]), top, frames, current, threshold: paramsAt(doc, current).fitness_threshold });
}
