// Actions: the only writers of the store (with review.js for the results and correct.js for
// corrections). Views call them on user input; the poller's job events arrive here. They
// talk to the REST API (api.js) and put what it answered into the state.

import { api, authHeaders, detailOf, getFrame, setApiHooks, setToken, withToken } from "./api.js";
import { connect, onJobEvent, pollSoon, receiveJob } from "./poller.js";
import * as review from "./review.js";
import * as correct from "./correct.js";
import { getState, update, videoById } from "./store.js";
import { fmt, formatBytes, refusal } from "./util.js";

const form = () => getState().form;
const setForm = (patch) => update({ form: { ...form(), ...patch } });

const NOTES_KEY = "psotrack-job-notes";

/** Remember what a job the page started is for (a correction from frame N, a replay). */
export function noteJob(jobId, note) {
  const jobNotes = { ...getState().jobNotes, [jobId]: note };
  update({ jobNotes });
  try { localStorage.setItem(NOTES_KEY, JSON.stringify(jobNotes)); } catch (_) { /* private mode */ }
}

/** Wire the API's hooks and the poller's events, then ask the server for everything. */
export function start() {
  setApiHooks({
    status: (ok, text) => {
      const server = getState().server;
      if (server.ok !== ok || (!ok && server.text !== text)) update({ server: { ...server, ok, text } });
    },
    unauthorized: () => update({ tokenNeeded: true }),
  });
  try { update({ jobNotes: JSON.parse(localStorage.getItem(NOTES_KEY) || "{}") || {} }); } catch (_) { /* none */ }
  onJobEvent((event) => {
    if (event.type === "jobs") jobsListed(event.jobs);
    else if (event.type === "job") jobChanged(event.job);
  });
  refreshAll();
  connect();
}

export function refreshAll() {
  loadHealth();
  loadVideos();
  loadCatalog();
  loadViewer();
  pollSoon();
}

// Server and token -------------------------------------------------------------------------

export async function loadHealth() {
  try {
    const health = await api("/api/health");
    update({ server: { ok: true, text: "", version: health.version || "" } });
  } catch (_) { /* the status hook said so */ }
}

export function submitToken(value) {
  setToken(value.trim());
  update({ tokenNeeded: false });
  refreshAll();
}

// Jobs (from the poller) -----------------------------------------------------------------

function jobsListed(list) {
  const first = !getState().listed;
  update({ jobs: new Map(list.map((job) => [job.job_id, job])), listed: true });
  if (first) review.firstList(list);
  review.jobsChanged();
  correct.jobsChanged();
}

function jobChanged(job) {
  const jobs = getState().jobs;
  if (jobs.get(job.job_id) === job) return;
  update({ jobs: new Map(jobs).set(job.job_id, job) });
}

/** A job the page just created or acted on: listed at once, then polled. */
export function jobKnown(job) {
  receiveJob(job);
  jobChanged(job);
  review.jobsChanged();
  pollSoon();
}

/** pause | resume | step | cancel on a job; a refusal is shown on its row. */
export async function jobAction(jobId, what) {
  const names = { pause: "Pause", resume: "Resume", step: "Step", cancel: "Cancel" };
  try {
    const job = what === "cancel" ? await api(`/api/jobs/${jobId}`, { method: "DELETE" })
                                  : await api(`/api/jobs/${jobId}/${what}`, { method: "POST" });
    const { [jobId]: _, ...rest } = getState().jobErrors;
    update({ jobErrors: rest });
    jobKnown(job);
  } catch (error) {  // e.g. 409: the job ended meanwhile
    update({ jobErrors: { ...getState().jobErrors, [jobId]: refusal(names[what], error).text } });
    pollSoon();
  }
}

// Videos and uploads ---------------------------------------------------------------------

export async function loadVideos(selectId = "") {
  let videos;
  try {
    videos = await api("/api/videos");
  } catch (error) {
    update({ videosError: refusal("Listing the videos", error).text });
    return;
  }
  update({ videos, videosError: "" });
  const wanted = selectId || form().videoId;
  chooseVideo(videos.some((v) => v.video_id === wanted) ? wanted : (videos[0] || {}).video_id || "", { focus: false });
}

/** A video's metadata on its own (a shared link opens its job before the list arrives). */
export async function fetchVideo(videoId) {
  if (!videoId || videoById(getState(), videoId)) return;
  try {
    const video = await api(`/api/videos/${encodeURIComponent(videoId)}`);
    update({ videoMeta: { ...getState().videoMeta, [videoId]: video } });
  } catch (_) { /* the results document says the size and rate too */ }
}

export async function removeVideo(video) {
  try {
    await api(`/api/videos/${encodeURIComponent(video.video_id)}`, { method: "DELETE" });
    update({ uploadMessage: { text: `Removed “${video.name}”.`, kind: "ok" } });
  } catch (error) {  // e.g. 409 while a job tracks it
    update({ uploadMessage: refusal(`Removing “${video.name}”`, error) });
  }
  loadVideos();
}

export function uploadFile(file) {
  const current = getState().upload;
  if (current && (current.phase === "sending" || current.phase === "checking")) {
    update({ uploadMessage: { text: "An upload is already running; wait for it to finish.", kind: "error" } });
    return;
  }
  const upload = { name: file.name, size: file.size, percent: 0, phase: "sending" };
  update({ upload, uploadMessage: null });
  const set = (patch) => update({ upload: { ...getState().upload, ...patch } });
  const data = new FormData();
  data.append("file", file, file.name);
  const xhr = new XMLHttpRequest();
  xhr.open("POST", "/api/videos");
  for (const [key, value] of Object.entries(authHeaders())) xhr.setRequestHeader(key, value);
  xhr.upload.addEventListener("progress", (event) => {
    if (event.lengthComputable) set({ percent: Math.round((100 * event.loaded) / event.total) });
  });
  xhr.upload.addEventListener("load", () => set({ percent: 100, phase: "checking" }));
  xhr.addEventListener("load", () => {
    let body = null;
    try { body = JSON.parse(xhr.responseText); } catch (_) { /* not JSON */ }
    if (xhr.status === 201 && body) {
      set({ percent: 100, phase: "done" });
      update({ uploadMessage: { kind: "ok", text: `Added “${body.name}”: ${body.frames} frames, ` +
        `${body.width}×${body.height}, ${fmt(body.fps)} fps. It is selected below, ready to track.` } });
      loadVideos(body.video_id);
      return;
    }
    if (xhr.status === 401) update({ tokenNeeded: true });
    set({ phase: "failed" });
    update({ uploadMessage: refusal(`Upload of ${file.name}`, { detail: detailOf(xhr.status, xhr.statusText, body) }) });
  });
  xhr.addEventListener("error", () => {
    set({ phase: "failed" });
    update({ uploadMessage: { kind: "error", text: `Upload of ${file.name} (${formatBytes(file.size)}) was cut ` +
      "off by the server or the network. If the file is very large, it may exceed the server's upload limit." } });
  });
  xhr.send(data);
}

// The job form ----------------------------------------------------------------------------

export async function loadCatalog() {
  try {
    const catalog = await api("/api/params");
    update({ catalog, catalogError: "" });
    resetParams();
  } catch (error) {
    update({ catalogError: refusal("Listing the parameters", error).text });
  }
}

const presetValue = (info, preset) => (info.presets[preset] !== undefined ? info.presets[preset] : info.presets.default);

function fieldValue(info, raw) {
  if (info.type === "bool") return Boolean(raw);
  if (info.choices || info.type === "str") return String(raw);
  const text = String(raw).trim();
  const number = Number(text);
  // Anything that is not a number goes to the server as typed: its 422 names the range.
  return text !== "" && Number.isFinite(number) ? number : text;
}

/** The parameters whose field differs from the chosen preset (only these are sent). */
export function editedParams(s) {
  const changes = {};
  if (!s.catalog) return changes;
  for (const info of s.catalog.params) {
    if (!(info.name in s.form.values)) continue;
    const value = fieldValue(info, s.form.values[info.name]);
    const base = presetValue(info, s.form.preset);
    const same = typeof value === "number" && typeof base === "number" ? Math.abs(value - base) < 1e-12 : value === base;
    if (!same) changes[info.name] = value;
  }
  return changes;
}

export function resetParams() {
  const { catalog } = getState();
  if (!catalog) return;
  const values = {};
  for (const info of catalog.params) values[info.name] = presetValue(info, form().preset);
  setForm({ values, error: "", errorField: "" });
}

export function choosePreset(preset) {
  setForm({ preset });
  resetParams();
}

export function editParam(name, value) {
  const f = form();
  setForm({ values: { ...f.values, [name]: value }, ...(f.errorField === name ? { errorField: "", error: "" } : {}) });
}

export function setPace(pace) { setForm({ pace }); }

/** The video the form tracks; its first frame is loaded for drawing the initial box. */
export async function chooseVideo(videoId, { focus = true } = {}) {
  const f = form();
  if (focus) setForm({ focus: (f.focus || 0) + 1 });
  if (videoId === f.videoId) return;
  setForm({ videoId, box: null, boxInvalid: false, image: null, imageFor: videoId, imageError: "" });
  if (!videoId) return;
  try {
    const image = await getFrame(videoId, 0);
    if (form().imageFor === videoId) setForm({ image });
  } catch (error) {
    if (form().imageFor === videoId) setForm({ imageError: `The first frame could not be loaded: ${error.detail}` });
  }
}

/** The initial box [x, y, w, h] in video pixels (values may be NaN while typed), or null. */
export function setBox(box) { setForm({ box, boxInvalid: false }); }

function fieldNamed(detail) {
  const { catalog } = getState();
  if (!catalog) return "";
  const named = catalog.params.map((p) => p.name)
    .filter((name) => new RegExp(`(^|[^\\w])${name}([^\\w]|$)`).test(detail))
    .sort((a, b) => b.length - a.length);
  return named[0] || "";
}

export async function submitJob() {
  const s = getState();
  const f = s.form;
  const video = videoById(s, f.videoId);
  if (!video) { setForm({ error: "Choose a video first (upload one or pick a sample)." }); return; }
  const body = video.sample ? { sample: video.name } : { video_id: video.video_id };
  body.preset = f.preset;
  const params = editedParams(s);
  if (Object.keys(params).length) body.params = params;
  if (f.box) {
    if (f.box.some((v) => !Number.isFinite(v))) {
      setForm({ error: "The initial box needs all four numbers x, y, w, h (or clear it for multi-target mode).", boxInvalid: true });
      return;
    }
    body.init = f.box;
  }
  if (f.pace && video.fps > 0) body.pace_fps = video.fps;
  setForm({ busy: true, error: "", errorField: "", boxInvalid: false });
  try {
    const job = await api("/api/jobs", { method: "POST", body });
    setForm({ busy: false });
    jobKnown(job);
    review.openJob(job.job_id);
  } catch (error) {
    const field = fieldNamed(error.detail);
    setForm({ busy: false, error: refusal("Starting the job", error).text, errorField: field,
              boxInvalid: !field && /\binit\b|window|box/i.test(error.detail) });
  }
}

// The live viewer -------------------------------------------------------------------------

const DEFAULT_VIEWER_PORT = 8080;

export async function loadViewer() {
  let info = null;
  try { info = await api("/api/viewer"); } catch (_) { info = null; }
  const host = window.location.hostname || "127.0.0.1";
  if (info && info.enabled) {
    // Through the relay (/viser/) the token travels once in the address; viser's own port
    // has no access check, so it is never sent there.
    const base = info.url || `${window.location.protocol}//${host}:${info.port || DEFAULT_VIEWER_PORT}/`;
    const url = new URL(base, window.location.href).pathname.startsWith("/viser") ? withToken(base) : base;
    update({ viewer: { enabled: true, url, asked: true } });
  } else {
    update({ viewer: { enabled: false, url: `${window.location.protocol}//${host}:${DEFAULT_VIEWER_PORT}/`, asked: Boolean(info) } });
  }
}
