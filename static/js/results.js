// 4. Reviewing a job's results like a video analyst: play the frames at the clip's rate
// (player.js prefetches them), step one frame or ten, jump to a track's first or last
// frame, a frame-number box; a timeline of track lifetimes (timeline.js); the selected
// track's panel (trackpanel.js); a fitness filter that hides weak boxes; corrections
// (correct.js); exports; "open in viewer at this frame". The address holds job, frame
// and track (urlstate.js). A running job shows its results so far and follows its newest frame.

import { api, hasToken } from "./api.js";
import * as correct from "./correct.js";
import { FrameRing, Player } from "./player.js";
import { drawFitnessPlot, drawPathPlot, frameAtX, trackSeries } from "./plots.js";
import { initRetune, updateRetune } from "./retune.js";
import { jobTitle, state, videoById } from "./state.js";
import { drawTimeline, frameAtTimelineX, rowAtTimelineY, timelineLayout, trackRuns } from "./timeline.js";
import { renderTrackPanel } from "./trackpanel.js";
import { writeHash } from "./urlstate.js";
import { $, ACTIVE, dpr, el, fitCanvas, fmt, plural, shortId, trackColour } from "./util.js";

const view = {
  jobId: null, job: null, doc: null, shown: null, loadedFor: null, video: null,
  byFrame: new Map(), series: null, top: 0, runs: null,
  frame: 0, image: null, imageIndex: -1, selected: null, minFitness: 0,
  userMoved: false,  // the user picked a frame: stop following the newest one
};
let onSelect = () => {};
let onJobCreated = () => {};
let viewerEnabled = false;

const ring = new FrameRing();
const player = new Player({ ring, draw: onDraw, state: playState, ended: () => writeState(true),
                            gaveUp: (index) => setNote(`Paused: frame ${index} did not arrive from the server.`, "error") });
window.psotrackPlayer = player;  // for the benchmark and the browser tests: stats(), frame

export const openJobId = () => view.jobId;

const slider = () => $("frame-slider");
const frameCount = () => Number(slider().max) + 1;

// Opening a job ------------------------------------------------------------------------

/** Open a job's results; `frame` and `track` (e.g. from the address) pick the view. */
export async function openResults(jobId, { focus = true, frame = null, track = null } = {}) {
  const job = state.jobs.get(jobId);
  if (!job) return;
  if (view.jobId !== jobId) {
    player.pause();
    correct.reset();
    Object.assign(view, { doc: null, shown: null, loadedFor: null, series: null, runs: null, top: 0, image: null,
                          imageIndex: -1, userMoved: false, selected: null, byFrame: new Map() });
    // A running job opens at its newest tracked frame and follows it.
    view.frame = ACTIVE.has(job.status) ? Math.max(0, job.frames_done - 1) : 0;
  }
  if (frame !== null) { view.frame = frame; view.userMoved = true; }
  if (track !== null) view.selected = track;
  view.jobId = jobId;
  view.job = job;
  $("results-empty").hidden = true;
  $("results-body").hidden = false;
  onSelect();
  await load();
  if (frame !== null) showFrame(frame);
  writeState(true);
  if (focus) {
    $("results").focus({ preventScroll: true });
    $("results").scrollIntoView({ behavior: "smooth", block: "start" });
  }
}

/** The job's video: its entry in the video list, else what its results document says (the
 *  list may not have arrived yet: a shared link opens the job first), else a placeholder. */
function videoForJob(job, doc) {
  const known = videoById(job.video_id);
  if (known) return known;
  const placeholder = { video_id: job.video_id, name: jobTitle(job), frames: job.frames_total, width: 640, height: 480, fps: 25 };
  if (!doc || !doc.video || !doc.video.width) return placeholder;
  return { ...placeholder, width: doc.video.width, height: doc.video.height, frames: doc.video.frames, fps: doc.video.fps };
}

const EXPORTS = [["download-mot", "mot", "mot.txt"], ["download-cvat", "cvat", "cvat.xml"],
                 ["download-coco", "coco", "coco.json"], ["download-yolo", "yolo", "yolo.zip"]];

async function load() {
  const job = view.job;
  // Every reload keeps the dimensions the results gave (a placeholder here mapped a drawn box
  // at 640x480 onto a 320x240 clip).
  view.video = videoForJob(job, view.loadedFor === job.job_id ? view.doc : null);
  const base = `/api/jobs/${job.job_id}`;
  $("download-json").href = `${base}/results`;
  $("download-json").setAttribute("download", `psotrack-${shortId(job.job_id)}.json`);
  for (const [id, format, suffix] of EXPORTS) {
    $(id).href = `${base}/export?format=${format}`;
    $(id).setAttribute("download", `psotrack-${shortId(job.job_id)}.${suffix}`);
  }
  renderSummary();
  updateRetune();
  if (ACTIVE.has(job.status)) {
    setDownloadsEnabled(false);
    setDoc(null);
    setupScrubber(Math.max(1, job.frames_done));
    await loadLive(job);
    return;
  }
  if (view.loadedFor === job.job_id && view.doc) return;
  try {
    const doc = await api(`${base}/results`);
    if (view.jobId !== job.job_id) return;  // another job was opened meanwhile
    view.loadedFor = job.job_id;
    view.video = videoForJob(job, doc);
    setDoc(doc);
    setDownloadsEnabled(true);
    if (!view.userMoved) view.frame = 0;  // watched it run: now browse it from the start
    const partial = doc.complete === false ? ` Partial results: the job stopped after ${plural(doc.frames.length, "frame")}.` : "";
    const from = doc.start_frame ? ` Tracked from frame ${doc.start_frame}.` : "";
    setNote(`${job.status === "done" ? "Done." : `Job ${job.status}.`}${partial}${from}`);
    setupScrubber(docFrameCount(doc));
    correct.jobOpened();
  } catch (error) {
    setDownloadsEnabled(false);
    setNote(`No results: ${error.detail}`, "error");
    setupScrubber(Math.max(1, job.frames_done));
  }
  renderSummary();
}

/** Frames to browse: the whole clip once it is complete, else up to the last one tracked. */
function docFrameCount(doc) {
  const last = doc.frames.length ? doc.frames[doc.frames.length - 1].frame : 0;
  if (doc.complete === false || doc.in_progress) return last + 1;
  return Math.max(last + 1, (doc.video && doc.video.frames) || 0);
}

/** A new results document (or null): derive what is drawn from it (a kept correction merged). */
function setDoc(doc) {
  view.doc = doc;
  refreshShown();
}

function refreshShown() {
  const shown = correct.displayDoc(view.doc);
  view.shown = shown;
  view.byFrame = new Map(shown ? shown.frames.map((f) => [f.frame, f]) : []);
  Object.assign(view, shown ? trackSeries(shown) : { series: null, top: 0 });
  view.runs = shown ? trackRuns(shown) : null;
  if (shown && view.selected !== null && !view.runs.has(view.selected)) view.selected = null;
  setupFilter();
  renderLegend();
  renderParamChanges();
  correct.correctedDownload(view.doc);
  drawPlots();
  drawFrame();
}

// While a job runs the server answers GET .../results with the results so far (a looping
// job: its latest complete pass). On 409 (queued, nothing tracked yet) the frames tracked
// so far are shown without boxes, and it is asked again a little later.
const LIVE_REFRESH_MS = 1000;
const RETRY_MS = 3000;

async function loadLive(job) {
  const waiting = job.loop
    ? "This job loops over the clip until it is cancelled (the live viewer below shows it); its results are available once it stops."
    : "Tracking… boxes appear here when the job ends. Meanwhile you can step through the frames tracked so far.";
  view.liveAt = Date.now();
  try {
    const doc = await api(`/api/jobs/${job.job_id}/results`);
    if (view.jobId !== job.job_id || !ACTIVE.has(view.job.status)) return;
    setDoc(doc);
    setDownloadsEnabled(true);  // the results so far
    if (job.loop) view.liveAt = Date.now() + RETRY_MS;  // a new pass comes every few seconds at most
    setNote(job.loop
      ? `This job loops over the clip until it is cancelled; shown: its latest complete pass (${doc.frames.length} frames).`
      : `Tracking… results so far (${plural(doc.frames.length, "frame")}); they update while it runs.`);
    const atEnd = view.frame >= frameCount() - 1;
    const n = docFrameCount(doc);
    slider().max = String(Math.max(0, n - 1));
    if (!player.playing) showFrame(atEnd && !view.userMoved ? n - 1 : view.frame);
  } catch (error) {
    if (error.status === 409) view.liveAt = Date.now() + RETRY_MS;
    if (!view.doc) setNote(waiting);
  }
}

/** Keep the open results in step with the polled job list. */
export function jobsUpdated() {
  if (!view.jobId) return;
  const job = state.jobs.get(view.jobId);
  if (!job) return;
  const wasActive = view.job && ACTIVE.has(view.job.status);
  view.job = job;
  if (ACTIVE.has(job.status)) {
    if (Date.now() - (view.liveAt || 0) >= LIVE_REFRESH_MS) loadLive(job);
    const n = Math.max(1, view.doc ? docFrameCount(view.doc) : job.frames_done);
    if (n !== frameCount()) {
      const atEnd = view.frame >= frameCount() - 1;
      slider().max = String(n - 1);
      if (!player.playing) showFrame(atEnd && !view.userMoved ? n - 1 : view.frame);
    }
    renderSummary();
  } else if (wasActive || view.loadedFor !== job.job_id) {
    load();
  }
  if (wasActive !== ACTIVE.has(job.status)) updateRetune();
}

function setDownloadsEnabled(enabled) {
  for (const id of ["download-json", ...EXPORTS.map((e) => e[0])]) {
    const link = $(id);
    link.classList.toggle("disabled", !enabled);
    if (enabled) link.removeAttribute("aria-disabled");
    else link.setAttribute("aria-disabled", "true");
  }
}

function setNote(text, kind = "") {
  const node = $("results-note");
  node.textContent = text;
  node.className = `message ${kind}`;
}

function renderSummary() {
  const { job, doc, video: v } = view;
  const bits = [`${jobTitle(job)} (${v.width}×${v.height}, ${fmt(v.fps || 25)} fps)`, `job ${shortId(job.job_id)}`, `${job.preset} preset`, job.status];
  if (doc) {
    bits.push(plural(doc.frames.length, "frame"), plural(doc.tracks.length, "track"));
    if (doc.timing && !doc.in_progress && doc.timing.frames_per_second > 0) bits.push(`${fmt(doc.timing.frames_per_second)} fps (${fmt(doc.timing.ms_per_frame)} ms per frame)`);
  }
  $("results-summary").textContent = bits.join(" · ");
  const active = ACTIVE.has(job.status);
  $("results-progress").hidden = !active;
  if (active) {
    $("results-progress-bar").value = Math.min(1, Math.max(0, job.progress || 0));
    $("results-progress-text").textContent = `${job.frames_done} / ${job.frames_total} frames · ${fmt(job.fps)} fps`;
  }
}

// Frames -------------------------------------------------------------------------------

function setupScrubber(count) {
  slider().max = String(Math.max(0, count - 1));
  $("frame-number").max = String(Math.max(0, count - 1));
  showFrame(Math.min(view.frame, Math.max(0, count - 1)));
}

/** A frame the user asked for (as opposed to following a running job's newest frame). */
function userSeek(index) {
  view.userMoved = true;
  showFrame(index);
}

function showFrame(index) {
  ring.setVideo(view.video.video_id, frameCount());
  player.count = frameCount();
  player.fps = view.video.fps || (view.doc && view.doc.video && view.doc.video.fps) || 25;
  player.seek(index);
}

/** The player shows frame `index` (`image` null: the picture is still on its way). */
function onDraw(index, image) {
  const n = frameCount();
  view.frame = index;
  slider().value = String(index);
  const label = `frame ${index} / ${n - 1}`;
  $("frame-label").textContent = label;
  slider().setAttribute("aria-valuetext", label);
  if (document.activeElement !== $("frame-number")) $("frame-number").value = String(index);
  $("frame-prev").disabled = index <= 0;
  $("frame-next").disabled = index >= n - 1;
  if (image) {
    view.image = image;
    view.imageIndex = index;
    drawFrame();
  }
  // While playing the plots follow at a lower rate: the frame itself comes first.
  const now = performance.now();
  if (!player.playing || now - (view.plotsAt || 0) >= PLAY_PLOTS_MS) {
    view.plotsAt = now;
    drawPlots();
  }
  writeState(false);
}

const PLAY_PLOTS_MS = 150;

function playState(playing) {
  const button = $("play-toggle");
  button.textContent = playing ? "❚❚ Pause" : "▶ Play";
  button.setAttribute("aria-pressed", playing ? "true" : "false");
  $("frame-canvas").dataset.playing = playing ? "1" : "0";
  if (!playing) {
    drawPlots();
    writeState(true);
  }
}

function writeState(now) {
  if (view.jobId) writeHash({ job: view.jobId, frame: view.frame, track: view.selected }, { now });
}

/** Whether a box passes the fitness filter. */
const visible = (t) => !(view.minFitness > 0) || (Number.isFinite(t.fitness) && t.fitness >= view.minFitness);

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

/** The frame with each track's box and id; tracked boxes solid, lost ones dashed and faint;
 * the selected track thicker; a correction's new boxes white. */
export function drawFrame() {
  if (!view.jobId) return;
  const canvas = $("frame-canvas");
  const v = view.video;
  const { w, h, scale } = fitCanvas(canvas, v.width, v.height, Math.max(240, window.innerHeight * 0.62));
  const ctx = canvas.getContext("2d");
  ctx.fillStyle = "#111";
  ctx.fillRect(0, 0, w, h);
  if (view.image) ctx.drawImage(view.image, 0, 0, w, h);
  const index = view.imageIndex;
  const frame = view.byFrame.get(index);
  const showLost = $("show-lost").checked;
  const showIds = $("show-ids").checked;
  const d = dpr();
  const line = Math.max(2, Math.round(2 * d));
  const described = [];
  let hidden = 0;
  // Lost boxes first, so that a tracked box is never drawn under a faint one.
  const tracks = [...(frame ? frame.tracks : [])].sort((a, b) => (a.state === "tracked") - (b.state === "tracked"));
  for (const t of tracks) {
    const lost = t.state !== "tracked";
    if (lost && !showLost) continue;
    if (!visible(t)) { hidden += 1; continue; }
    const selected = t.id === view.selected;
    strokeBox(ctx, t, { scale, d, w, colour: trackColour(t.id), lost, width: selected ? line * 2 : line,
                        dash: lost ? [6 * d, 5 * d] : null, label: showIds ? `${t.id}${lost ? " lost" : ""}` : "" });
    const [bx, by, bW, bH] = t.box.map(Math.round);
    described.push(`track ${t.id} ${t.state} at x ${bx}, y ${by}, ${bW} by ${bH}`);
  }
  for (const t of correct.overlayAt(index)) {
    strokeBox(ctx, t, { scale, d, w, colour: "#ffffff", lost: t.state !== "tracked", width: line,
                        dash: t.state !== "tracked" ? [6 * d, 5 * d] : null, label: `${t.id} new` });
    const [bx, by, bW, bH] = t.box.map(Math.round);
    described.push(`new track ${t.id} ${t.state} at x ${bx}, y ${by}, ${bW} by ${bH}`);
  }
  const drawn = correct.drawnBox();
  if (drawn) {
    strokeBox(ctx, { box: drawn }, { scale, d, w, colour: "#ffffff", lost: false, width: line, dash: [4 * d, 3 * d], label: "" });
  }
  canvas.dataset.frame = String(index);
  canvas.dataset.scale = String(scale);
  canvas.dataset.hidden = String(hidden);
  canvas.setAttribute("aria-label", `Frame ${index}: ${described.length ? described.join("; ") : "no boxes"}` +
    (hidden ? `; ${hidden} below the fitness filter` : ""));
}

export function drawPlots() {
  if (!view.jobId) return;
  const live = view.job && ACTIVE.has(view.job.status);
  drawFitnessPlot($("fitness-plot"), {
    series: view.series, top: view.top, frames: frameCount(), current: view.frame,
    threshold: view.doc && view.doc.params ? view.doc.params.fitness_threshold : undefined,
    message: live ? "fitness appears when the job ends" : "no results",
  });
  drawPathPlot($("path-plot"), { series: view.series, video: view.video, image: view.image, current: view.frame });
  drawTimeline($("timeline"), {
    runs: view.runs, frames: frameCount(), current: view.frame, selected: view.selected,
    markers: (view.shown ? view.shown.param_changes || [] : []).slice(1).map((c) => c.frame),
    message: view.shown ? "no tracks" : (live ? "tracks appear as the job runs" : "no results"),
  });
  renderTrackPanel({ doc: view.shown, series: view.series, id: view.selected, frames: frameCount(), current: view.frame });
}

// Tracks: legend, selection, filter ------------------------------------------------------

function trackIds() {
  return view.runs ? [...view.runs.keys()] : [];
}

function selectTrack(id, { seek = false } = {}) {
  view.selected = id;
  for (const li of $("track-legend").querySelectorAll("li[data-track-id]")) {
    li.classList.toggle("selected", Number(li.dataset.trackId) === id);
  }
  correct.trackSelected(id);
  const span = spanOf(id);
  if (seek && span && (view.frame < span[0] || view.frame > span[1])) userSeek(span[0]);
  drawFrame();
  drawPlots();
  writeState(true);
}

/** [first, last] frame of track `id` in the shown results (any state), or null. */
function spanOf(id) {
  const runs = view.runs && view.runs.get(id);
  return runs && runs.length ? [runs[0].start, runs[runs.length - 1].end] : null;
}

function renderLegend() {
  const doc = view.shown;
  const items = (doc ? doc.tracks : []).map((t) => el("li", { "data-track-id": t.id, class: t.id === view.selected ? "selected" : "" },
    el("span", { class: "swatch", style: `background:${trackColour(t.id)}`, "aria-hidden": "true" }),
    el("button", { type: "button", class: "link-button", text: `id ${t.id}: frames ${t.first_frame}–${t.last_frame}`,
                   "aria-label": `Select track ${t.id}`, onclick: () => selectTrack(t.id, { seek: true }) }),
    el("button", { type: "button", class: "link-button", text: "go to start",
                   "aria-label": `Go to the first frame of track ${t.id}`, onclick: () => { selectTrack(t.id); userSeek(t.first_frame); } })));
  if (doc && !items.length) items.push(el("li", { text: "No tracks were found in this clip." }));
  $("track-legend").replaceChildren(...items);
}

function setupFilter() {
  const input = $("fitness-filter");
  const top = Math.max(1, view.top || 0) * 1.15;
  input.max = top.toFixed(2);
  input.step = "0.01";
  if (view.minFitness > top) view.minFitness = top;
  input.value = String(view.minFitness);
  renderFilterLabel();
}

function renderFilterLabel() {
  $("fitness-filter-value").textContent = view.minFitness > 0 ? `≥ ${fmt(view.minFitness, 2)}` : "off";
}

function renderParamChanges() {
  const changes = (view.doc && view.doc.param_changes) || [];
  const items = [];
  let previous = null;
  for (const change of changes) {
    const at = el("strong", { text: `frame ${change.frame}: ` });
    if (previous === null) {
      const preset = view.job ? view.job.preset : "";
      const edited = state.catalog
        ? state.catalog.params.filter((p) => p.presets[preset] !== undefined && p.presets[preset] !== change.params[p.name])
        : [];
      items.push(el("li", {}, at, edited.length
        ? `started from the ${preset} preset with ${edited.map((p) => `${p.name} = ${change.params[p.name]}`).join(", ")}`
        : `started with the ${preset} preset unchanged`));
    } else {
      const diff = Object.keys(change.params).filter((k) => JSON.stringify(change.params[k]) !== JSON.stringify(previous[k]));
      items.push(el("li", {}, at,
        diff.length ? diff.map((k) => `${k} ${previous[k]} → ${change.params[k]}`).join(", ") : "no change", " ",
        el("button", { type: "button", class: "link-button", text: "show", "aria-label": `Go to frame ${change.frame}`,
                       onclick: () => userSeek(change.frame) })));
    }
    previous = { ...(previous || {}), ...change.params };
  }
  $("param-changes").replaceChildren(...items);
  $("param-changes-none").hidden = !view.doc || changes.length > 1;
}

/** The parameter catalogue arrived: it names what differs from the preset and feeds the retune form. */
export function catalogLoaded() {
  updateRetune();
  if (view.doc) renderParamChanges();
}

/** Whether the live viewer runs (it enables "open in viewer at this frame"). */
export function viewerAvailable(enabled) {
  viewerEnabled = Boolean(enabled);
  const button = $("open-in-viewer");
  button.disabled = !viewerEnabled;
  button.title = viewerEnabled ? "" : "The live viewer is not running on this server (started with --no-viewer).";
}

async function openInViewer() {
  if (!view.doc || !viewerEnabled) return;
  player.pause();
  const node = $("viewer-replay-message");
  try {
    const answer = await api(`/api/jobs/${view.jobId}/replay`, { method: "POST", body: { frame: view.frame } });
    onJobCreated(answer.job);
    node.className = "message ok";
    node.textContent = `Replaying job ${shortId(view.jobId)} exactly (its seed and parameters) up to frame ${answer.frame} ` +
      `as job ${shortId(answer.job.job_id)}; the viewer below pauses there. Step, resume or cancel it from the viewer or the job list.`;
    $("viewer").scrollIntoView({ behavior: "smooth", block: "start" });
  } catch (error) {
    node.className = "message error";
    node.textContent = `The replay could not be started: ${error.detail}`;
  }
}

// Controls -----------------------------------------------------------------------------

async function download(event) {
  const link = event.currentTarget;
  if (link.classList.contains("disabled")) { event.preventDefault(); return; }
  if (!hasToken() || link.href.startsWith("blob:")) return;  // a plain link does it
  // With a token a plain link cannot send it: fetch the file and save the blob.
  event.preventDefault();
  try {
    const response = await api(link.getAttribute("href"), { raw: true });
    const url = URL.createObjectURL(await response.blob());
    const a = el("a", { href: url, download: link.getAttribute("download") });
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10_000);
  } catch (error) {
    setNote(`Download failed: ${error.detail}`, "error");
  }
}

/** The keys of a video review tool (CVAT's among them). */
function onKey(event) {
  if (!view.jobId || event.altKey || event.ctrlKey || event.metaKey) return;
  const target = event.target;
  if (target && target.closest && target.closest("input, select, textarea, [contenteditable]")) return;
  const key = event.key;
  const step = event.shiftKey ? 10 : 1;
  if (key === " " || key === "Spacebar") {
    if (target && target.closest && target.closest("button, a, summary")) return;  // they take Space themselves
    event.preventDefault();
    if (!player.playing) view.userMoved = true;
    player.toggle();
  } else if (key === "ArrowLeft" || key === "ArrowRight" || key === "d" || key === "f" || key === "D" || key === "F") {
    event.preventDefault();
    const back = key === "ArrowLeft" || key.toLowerCase() === "d";
    userSeek(view.frame + (back ? -step : step));
  } else if (key === "Home" || key === "End") {
    event.preventDefault();
    const span = view.selected !== null ? spanOf(view.selected) : null;
    userSeek(key === "Home" ? (span ? span[0] : 0) : (span ? span[1] : frameCount() - 1));
  } else if (key === "ArrowUp" || key === "ArrowDown") {
    const ids = trackIds();
    if (!ids.length) return;
    event.preventDefault();
    const at = ids.indexOf(view.selected);
    const next = at < 0 ? (key === "ArrowDown" ? 0 : ids.length - 1)
                        : Math.max(0, Math.min(ids.length - 1, at + (key === "ArrowDown" ? 1 : -1)));
    selectTrack(ids[next]);
  }
}

/** selected(): the open job changed (the job list highlights it); cancel(jobId); created(job): a job the page started. */
export function initResults(selected, cancel, created = () => {}) {
  onSelect = selected;
  onJobCreated = created;
  $("results-cancel").addEventListener("click", () => { if (view.jobId) cancel(view.jobId); });
  initRetune(() => view.job);
  slider().addEventListener("input", () => userSeek(Number(slider().value)));
  $("frame-prev").addEventListener("click", () => userSeek(view.frame - 1));
  $("frame-next").addEventListener("click", () => userSeek(view.frame + 1));
  $("frame-back10").addEventListener("click", () => userSeek(view.frame - 10));
  $("frame-fwd10").addEventListener("click", () => userSeek(view.frame + 10));
  $("play-toggle").addEventListener("click", () => { view.userMoved = true; player.toggle(); });
  const number = $("frame-number");
  const go = () => { if (number.value.trim() !== "" && Number.isFinite(Number(number.value))) userSeek(Number(number.value)); };
  number.addEventListener("change", go);
  number.addEventListener("keydown", (event) => { if (event.key === "Enter") { event.preventDefault(); go(); } });
  $("show-lost").addEventListener("change", drawFrame);
  $("show-ids").addEventListener("change", drawFrame);
  $("fitness-filter").addEventListener("input", () => {
    view.minFitness = Number($("fitness-filter").value) || 0;
    renderFilterLabel();
    drawFrame();
  });
  for (const id of ["download-json", "download-corrected", ...EXPORTS.map((e) => e[0])]) $(id).addEventListener("click", download);
  $("open-in-viewer").addEventListener("click", openInViewer);
  document.addEventListener("keydown", onKey);

  // Click or drag on the fitness plot to go to that frame.
  const plot = $("fitness-plot");
  let dragging = false;
  plot.addEventListener("pointerdown", (event) => {
    dragging = true;
    plot.setPointerCapture(event.pointerId);
    userSeek(frameAtX(plot, event.clientX, frameCount()));
  });
  plot.addEventListener("pointermove", (event) => { if (dragging) userSeek(frameAtX(plot, event.clientX, frameCount())); });
  plot.addEventListener("pointerup", () => { dragging = false; });

  // The timeline: click (or drag) to seek; a click on a row selects its track.
  const timeline = $("timeline");
  let scrubbing = false;
  const at = (event) => {
    const rect = timeline.getBoundingClientRect();
    const layout = timelineLayout(rect.width, trackIds().length, frameCount());
    return { frame: frameAtTimelineX(layout, event.clientX - rect.left),
             row: rowAtTimelineY(layout, event.clientY - rect.top, trackIds().length) };
  };
  timeline.addEventListener("pointerdown", (event) => {
    scrubbing = true;
    timeline.setPointerCapture(event.pointerId);
    const { frame, row } = at(event);
    if (row >= 0) view.selected = trackIds()[row];
    userSeek(frame);
    if (row >= 0) selectTrack(trackIds()[row]);
  });
  timeline.addEventListener("pointermove", (event) => { if (scrubbing) userSeek(at(event).frame); });
  timeline.addEventListener("pointerup", () => { scrubbing = false; writeState(true); });

  correct.initCorrect({
    view: () => ({ jobId: view.jobId, job: view.job, doc: view.doc, frame: view.frame, video: view.video, selected: view.selected }),
    redraw: drawFrame,
    seek: userSeek,
    pause: () => player.pause(),
    changed: refreshShown,
    jobCreated: (job) => onJobCreated(job),
  });
}
