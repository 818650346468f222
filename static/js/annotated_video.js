// The open job's annotated MP4 (its results drawn on its clip by the server): the
// "Download annotated MP4" link beside the other downloads, the drawing options, the
// render's progress, and an inline <video> player as an alternative to the JPEG frame
// player. Self-contained: app.js tells it which job is open (`showJob`); it speaks only
// GET/POST /api/jobs/{id}/video and GET /api/jobs/{id}/video/progress.

import { api, hasToken } from "./api.js";
import { $, ACTIVE, formatBytes, shortId } from "./util.js";

const POLL_MS = 300;
const TRAIL_FRAMES = 40;  // the server's default trail length

let job = null;          // the open job (a GET /api/jobs item), or null
let last = null;         // the last progress answer for the current job and options
let watch = 0;           // bumps on every job or option change: stale polls stop
let objectUrl = null;    // a blob: URL of the video (with a token a <video> cannot send it)

const frameParts = () => [$("frame-canvas").parentElement, document.querySelector(".scrub-row"),
                          document.querySelector(".player-row"), document.querySelector(".view-options")];

function options() {
  return {
    trails: $("video-trails").checked ? TRAIL_FRAMES : 0,
    ids: $("video-ids").checked,
    lost: $("video-lost").checked,
    swarm: $("video-swarm").checked,
  };
}

function query() {
  const o = options();
  return `trails=${o.trails}&ids=${o.ids}&lost=${o.lost}&swarm=${o.swarm}`;
}

const videoUrl = (jobId) => `/api/jobs/${jobId}/video?${query()}`;
const fileName = () => `psotrack-${shortId(job.job_id)}${options().swarm ? "-swarm" : ""}.mp4`;

function setLinkEnabled(enabled, title) {
  const link = $("download-video");
  link.classList.toggle("disabled", !enabled);
  if (enabled) link.removeAttribute("aria-disabled");
  else link.setAttribute("aria-disabled", "true");
  link.title = title || "";
  $("video-play").disabled = !enabled;
}

/** Show a progress answer (or a local message). */
function show(progress, message = "") {
  const bar = $("video-progress");
  const busy = progress && (progress.state === "queued" || progress.state === "rendering");
  bar.hidden = !busy;
  if (busy) bar.value = progress.progress;
  let text = message;
  if (!text && progress) {
    if (progress.state === "queued") text = "Waiting for a free render slot…";
    else if (progress.state === "rendering") text = `Rendering frame ${progress.frames_done} of ${progress.frames_total}…`;
    else if (progress.state === "ready") text = `Ready: ${progress.frames_total} frames, ${formatBytes(progress.size_bytes)}.`;
    else if (progress.state === "failed") text = `The render failed: ${progress.error}`;
    if (progress.swarm_note) text += ` ${progress.swarm_note}`;
  }
  const status = $("video-status");
  status.textContent = text;
  status.dataset.state = progress ? progress.state : "";
  status.classList.toggle("error", Boolean(progress && progress.state === "failed"));
}

/** The open job changed (another job, or its status): called by app.js. */
export function showJob(next) {
  const same = job && next && next.job_id === job.job_id;
  const statusChanged = !same || job.status !== next.status;
  job = next || null;
  if (!same) {
    showFrames();
    last = null;
  }
  if (statusChanged) refresh();
}

async function refresh() {
  watch += 1;
  const mine = watch;
  releaseObjectUrl();
  last = null;
  if (!job) { show(null); setLinkEnabled(false); return; }
  if (ACTIVE.has(job.status)) {
    setLinkEnabled(false, "available when the job has ended");
    show(null, "The annotated MP4 can be made once the job has ended.");
    return;
  }
  setLinkEnabled(true);
  $("download-video").href = videoUrl(job.job_id);
  $("download-video").setAttribute("download", fileName());
  try {
    const progress = await api(`/api/jobs/${job.job_id}/video/progress?${query()}`);
    if (mine !== watch) return;
    last = progress;
    show(progress, progress.state === "none" ? "Rendered when you download or play it." : "");
    if (progress.state === "queued" || progress.state === "rendering") follow(mine).catch(() => {});
  } catch (error) {
    if (mine !== watch) return;
    show(null, `No annotated MP4: ${error.detail}`);
    setLinkEnabled(false, error.detail);
  }
}

let following = null;    // {watch, promise} of the poll loop under way

/** Poll the render until it ends (one loop per job and options, however many ask);
 *  resolves with the ready progress, rejects on failure. */
function follow(mine) {
  if (following && following.watch === mine) return following.promise;
  const promise = pollUntilEnded(mine).finally(() => {
    if (following && following.promise === promise) following = null;
  });
  following = { watch: mine, promise };
  return promise;
}

async function pollUntilEnded(mine) {
  const jobId = job.job_id;
  for (;;) {
    const progress = await api(`/api/jobs/${jobId}/video/progress?${query()}`);
    if (mine !== watch) throw new Error("superseded");
    last = progress;
    show(progress);
    if (progress.state === "ready") return progress;
    if (progress.state === "failed" || progress.state === "none") throw new Error(progress.error || "the render stopped");
    await new Promise((resolve) => setTimeout(resolve, POLL_MS));
  }
}

/** Render the video with the current options unless cached; resolves once it is ready. */
async function ensureRendered() {
  if (last && last.state === "ready") return last;
  const mine = watch;
  const started = await api(`/api/jobs/${job.job_id}/video?${query()}`, { method: "POST" });
  if (mine !== watch) throw new Error("superseded");
  last = started;
  show(started);
  return started.state === "ready" ? started : follow(mine);
}

function releaseObjectUrl() {
  if (objectUrl) URL.revokeObjectURL(objectUrl);
  objectUrl = null;
}

/** A URL the page can load the video from: the API's own (Range works, so <video> seeks),
 *  or, when the server needs a token (a plain URL cannot carry it), the fetched file. */
async function loadableUrl() {
  const url = videoUrl(job.job_id);
  if (!hasToken()) return url;
  if (!objectUrl) {
    const response = await api(url, { raw: true });
    objectUrl = URL.createObjectURL(await response.blob());
  }
  return objectUrl;
}

async function onDownload(event) {
  event.preventDefault();
  if (!job || $("download-video").classList.contains("disabled")) return;
  try {
    await ensureRendered();
    const a = document.createElement("a");
    a.href = await loadableUrl();
    a.download = fileName();
    document.body.append(a);
    a.click();
    a.remove();
  } catch (error) {
    if (error.message !== "superseded") show(last, `Download failed: ${error.detail || error.message}`);
  }
}

function showFrames() {
  const wrap = $("annotated-player-wrap");
  if (wrap.hidden) return;
  const video = $("annotated-player");
  video.pause();
  video.removeAttribute("src");
  video.load();
  wrap.hidden = true;
  for (const part of frameParts()) if (part) part.hidden = false;
  $("video-play").textContent = "Play it here";
  $("video-play").setAttribute("aria-pressed", "false");
}

async function onPlay() {
  if (!job) return;
  if (!$("annotated-player-wrap").hidden) { showFrames(); return; }
  try {
    await ensureRendered();
    const video = $("annotated-player");
    video.src = await loadableUrl();
    if (window.psotrackPlayer) window.psotrackPlayer.pause();  // the frame player stops while hidden
    for (const part of frameParts()) if (part) part.hidden = true;
    $("annotated-player-wrap").hidden = false;
    $("video-play").textContent = "Back to the frame player";
    $("video-play").setAttribute("aria-pressed", "true");
    $("annotated-player-wrap").scrollIntoView({ behavior: "smooth", block: "nearest" });
  } catch (error) {
    if (error.message !== "superseded") show(last, `Cannot play it: ${error.detail || error.message}`);
  }
}

export function initAnnotatedVideo() {
  $("download-video").addEventListener("click", onDownload);
  $("video-play").addEventListener("click", onPlay);
  $("annotated-player-back").addEventListener("click", showFrames);
  for (const id of ["video-trails", "video-ids", "video-lost", "video-swarm"]) {
    $(id).addEventListener("change", () => { showFrames(); refresh(); });
  }
  setLinkEnabled(false);
}
