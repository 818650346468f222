// 4. Browsing a job's results: step or scrub through the frames with the boxes drawn over
// them (tracked solid, lost dashed and faint), the fitness and path plots, the parameter
// changes made while it ran, and the downloads. A running job shows its results so far and
// follows its newest frame.

import { api, getFrame, hasToken } from "./api.js";
import { drawFitnessPlot, drawPathPlot, frameAtX, trackSeries } from "./plots.js";
import { initRetune, updateRetune } from "./retune.js";
import { jobTitle, state, videoById } from "./state.js";
import { $, ACTIVE, dpr, el, fitCanvas, fmt, plural, shortId, trackColour } from "./util.js";

const view = {
  jobId: null, job: null, doc: null, loadedFor: null, video: null,
  series: null, top: 0,
  frame: 0, wanted: 0, loading: false, image: null, imageIndex: -1,
  userMoved: false,  // the user picked a frame: stop following the newest one
};
let onSelect = () => {};

export const openJobId = () => view.jobId;

const slider = () => $("frame-slider");
const frameCount = () => Number(slider().max) + 1;

// Opening a job ------------------------------------------------------------------------

export async function openResults(jobId, { focus = true } = {}) {
  const job = state.jobs.get(jobId);
  if (!job) return;
  if (view.jobId !== jobId) {
    Object.assign(view, { doc: null, loadedFor: null, series: null, top: 0, image: null, imageIndex: -1,
                          userMoved: false });
    // A running job opens at its newest tracked frame and follows it.
    view.frame = ACTIVE.has(job.status) ? Math.max(0, job.frames_done - 1) : 0;
  }
  view.jobId = jobId;
  view.job = job;
  $("results-empty").hidden = true;
  $("results-body").hidden = false;
  onSelect();
  await load();
  if (focus) {
    $("results").focus({ preventScroll: true });
    $("results").scrollIntoView({ behavior: "smooth", block: "start" });
  }
}

function videoForJob(job) {
  return videoById(job.video_id) ||
    { video_id: job.video_id, name: jobTitle(job), frames: job.frames_total, width: 640, height: 480, fps: 25 };
}

async function load() {
  const job = view.job;
  view.video = videoForJob(job);
  const base = `/api/jobs/${job.job_id}`;
  $("download-json").href = `${base}/results`;
  $("download-json").setAttribute("download", `psotrack-${shortId(job.job_id)}.json`);
  $("download-mot").href = `${base}/results.mot`;
  $("download-mot").setAttribute("download", `psotrack-${shortId(job.job_id)}.mot.txt`);
  renderSummary();
  updateRetune();
  if (ACTIVE.has(job.status)) {
    setDownloadsEnabled(false);
    Object.assign(view, { doc: null, loadedFor: null, series: null });
    renderLegend();
    renderParamChanges();
    setupScrubber(Math.max(1, job.frames_done));
    await loadLive(job);
    return;
  }
  if (view.loadedFor === job.job_id && view.doc) return;
  try {
    const doc = await api(`${base}/results`);
    if (view.jobId !== job.job_id) return;  // another job was opened meanwhile
    view.doc = doc;
    view.loadedFor = job.job_id;
    if (doc.video && doc.video.width && !videoById(job.video_id)) {
      view.video = { ...view.video, width: doc.video.width, height: doc.video.height, frames: doc.video.frames };
    }
    Object.assign(view, trackSeries(doc));
    setDownloadsEnabled(true);
    if (!view.userMoved) view.frame = 0;  // watched it run: now browse it from the start
    const partial = doc.complete === false ? ` Partial results: the job stopped after ${plural(doc.frames.length, "frame")}.` : "";
    setNote(`${job.status === "done" ? "Done." : `Job ${job.status}.`}${partial}`);
    setupScrubber(doc.frames.length);
    renderLegend();
    renderParamChanges();
  } catch (error) {
    setDownloadsEnabled(false);
    setNote(`No results: ${error.detail}`, "error");
    setupScrubber(Math.max(1, job.frames_done));
  }
  renderSummary();
}

// While a job runs the server answers GET .../results with the results so far (a looping
// job: its latest complete pass). On 409 (queued, nothing tracked yet, or a server that
// gives results only at the end) the frames tracked so far are shown without boxes, and
// it is asked again a little later.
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
    view.doc = doc;
    Object.assign(view, trackSeries(doc));
    setDownloadsEnabled(true);  // the results so far
    if (job.loop) view.liveAt = Date.now() + RETRY_MS;  // a new pass comes every few seconds at most
    setNote(job.loop
      ? `This job loops over the clip until it is cancelled; shown: its latest complete pass (${doc.frames.length} frames).`
      : `Tracking… results so far (${plural(doc.frames.length, "frame")}); they update while it runs.`);
    const atEnd = view.frame >= frameCount() - 1;
    slider().max = String(Math.max(0, doc.frames.length - 1));
    renderLegend();
    renderParamChanges();
    showFrame(atEnd && !view.userMoved ? doc.frames.length - 1 : view.frame);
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
    const n = Math.max(1, view.doc ? view.doc.frames.length : job.frames_done);
    if (n !== frameCount()) {
      const atEnd = view.frame >= frameCount() - 1;
      slider().max = String(n - 1);
      showFrame(atEnd && !view.userMoved ? n - 1 : view.frame);
    }
    renderSummary();
  } else if (wasActive || view.loadedFor !== job.job_id) {
    load();
  }
  if (wasActive !== ACTIVE.has(job.status)) updateRetune();
}

function setDownloadsEnabled(enabled) {
  for (const id of ["download-json", "download-mot"]) {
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
  const bits = [`${jobTitle(job)} (${v.width}×${v.height})`, `job ${shortId(job.job_id)}`, `${job.preset} preset`, job.status];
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
  showFrame(Math.min(view.frame, Math.max(0, count - 1)));
}

/** A frame the user asked for (as opposed to following a running job's newest frame). */
function userSeek(index) {
  view.userMoved = true;
  showFrame(index);
}

function showFrame(index) {
  const n = frameCount();
  index = Math.max(0, Math.min(n - 1, Math.round(index)));
  view.frame = index;
  slider().value = String(index);
  const label = `frame ${index} / ${n - 1}`;
  $("frame-label").textContent = label;
  slider().setAttribute("aria-valuetext", label);
  $("frame-prev").disabled = index <= 0;
  $("frame-next").disabled = index >= n - 1;
  requestImage(index);
  drawPlots();
}

/** Fetch frame `index`; while one is in flight only the newest request is kept. */
async function requestImage(index) {
  view.wanted = index;
  if (view.loading) return;
  view.loading = true;
  try {
    for (;;) {
      const target = view.wanted;
      const videoId = view.video.video_id;
      let image = null;
      try { image = await getFrame(videoId, target); } catch (error) { setNote(`Frame ${target}: ${error.detail}`, "error"); }
      if (view.wanted !== target || view.video.video_id !== videoId) continue;
      view.image = image;
      view.imageIndex = target;
      drawFrame();
      drawPlots();
      for (let k = 1; k <= 3; k += 1) if (target + k < frameCount()) getFrame(videoId, target + k).catch(() => {});
      break;
    }
  } finally {
    view.loading = false;
  }
}

/** The frame with each track's box and id; tracked boxes solid, lost ones dashed and faint. */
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
  const frame = view.doc && view.doc.frames[index];
  const showLost = $("show-lost").checked;
  const showIds = $("show-ids").checked;
  const d = dpr();
  const line = Math.max(2, Math.round(2 * d));
  const described = [];
  // Lost boxes first, so that a tracked box is never drawn under a faint one.
  const tracks = [...(frame ? frame.tracks : [])].sort((a, b) => (a.state === "tracked") - (b.state === "tracked"));
  for (const t of tracks) {
    const lost = t.state !== "tracked";
    if (lost && !showLost) continue;
    const [x, y, bw, bh] = t.box.map((c) => c * scale);
    const colour = trackColour(t.id);
    ctx.save();
    ctx.strokeStyle = colour;
    ctx.lineWidth = line;
    if (lost) {
      ctx.globalAlpha = 0.45;
      ctx.setLineDash([6 * d, 5 * d]);
    }
    ctx.strokeRect(x, y, bw, bh);
    if (showIds) {
      const text = `${t.id}${lost ? " lost" : ""}`;
      ctx.setLineDash([]);
      ctx.font = `bold ${Math.round(12 * d)}px system-ui, sans-serif`;
      const tw = ctx.measureText(text).width + 6 * d;
      const th = 16 * d;
      const lx = Math.min(Math.max(0, x), w - tw);
      const ly = y - th >= 0 ? y - th : Math.max(0, y) + line;  // above the box, or inside at the top edge
      ctx.fillStyle = colour;
      ctx.fillRect(lx, ly, tw, th);
      ctx.fillStyle = "#000";
      ctx.fillText(text, lx + 3 * d, ly + 12 * d);
    }
    ctx.restore();
    const [bx, by, bW, bH] = t.box.map(Math.round);
    described.push(`track ${t.id} ${t.state} at x ${bx}, y ${by}, ${bW} by ${bH}`);
  }
  canvas.dataset.frame = String(index);
  canvas.dataset.scale = String(scale);
  canvas.setAttribute("aria-label", `Frame ${index}: ${described.length ? described.join("; ") : "no boxes"}`);
}

export function drawPlots() {
  if (!view.jobId) return;
  drawFitnessPlot($("fitness-plot"), {
    series: view.series, top: view.top, frames: frameCount(), current: view.frame,
    threshold: view.doc && view.doc.params ? view.doc.params.fitness_threshold : undefined,
    message: view.job && ACTIVE.has(view.job.status) ? "fitness appears when the job ends" : "no results",
  });
  drawPathPlot($("path-plot"), { series: view.series, video: view.video, image: view.image, current: view.frame });
}

// Legend and parameter changes ---------------------------------------------------------

function renderLegend() {
  const doc = view.doc;
  const items = (doc ? doc.tracks : []).map((t) => el("li", { "data-track-id": t.id },
    el("span", { class: "swatch", style: `background:${trackColour(t.id)}`, "aria-hidden": "true" }),
    el("span", { text: `id ${t.id}: frames ${t.first_frame}–${t.last_frame}` }),
    el("button", { type: "button", class: "link-button", text: "go to start",
                   "aria-label": `Go to the first frame of track ${t.id}`, onclick: () => userSeek(t.first_frame) })));
  if (doc && !items.length) items.push(el("li", { text: "No tracks were found in this clip." }));
  $("track-legend").replaceChildren(...items);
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

// Controls -----------------------------------------------------------------------------

async function download(event) {
  const link = event.currentTarget;
  if (link.classList.contains("disabled")) { event.preventDefault(); return; }
  if (!hasToken()) return;  // a plain link does it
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

/** selected(): the open job changed (the job list highlights it); cancel(jobId). */
export function initResults(selected, cancel) {
  onSelect = selected;
  $("results-cancel").addEventListener("click", () => { if (view.jobId) cancel(view.jobId); });
  initRetune(() => view.job);
  slider().addEventListener("input", () => userSeek(Number(slider().value)));
  $("frame-prev").addEventListener("click", () => userSeek(view.frame - 1));
  $("frame-next").addEventListener("click", () => userSeek(view.frame + 1));
  $("show-lost").addEventListener("change", drawFrame);
  $("show-ids").addEventListener("change", drawFrame);
  $("download-json").addEventListener("click", download);
  $("download-mot").addEventListener("click", download);

  // Left / Right step a frame anywhere on the page except in inputs (the slider has its own).
  document.addEventListener("keydown", (event) => {
    if (!view.jobId || event.altKey || event.ctrlKey || event.metaKey) return;
    if (event.key !== "ArrowLeft" && event.key !== "ArrowRight") return;
    const target = event.target;
    if (target && target.closest && target.closest("input, select, textarea, [contenteditable]")) return;
    event.preventDefault();
    userSeek(view.frame + (event.key === "ArrowLeft" ? -1 : 1));
  });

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
}
