// Actions of the results panel: open a job, load its results (so far, while it runs), the
// play clock (player.js) and seeking, track selection, the fitness filter, retuning a running
// job, downloads, and "open in viewer at this frame". Frames are numbered from 0 everywhere,
// as in the API and the results document (SPEC.md); only the MOT export counts from 1.

import { api, saveDownload } from "./api.js";
import { fetchVideo, jobKnown, noteJob } from "./actions.js";
import * as correct from "./correct.js";
import { FrameRing, Player } from "./player.js";
import { getState, isStream, renderNow, reviewFrameCount, reviewVideo, subscribe, update } from "./store.js";
import { parseHash } from "./urlstate.js";
import { ACTIVE, plural, refusal, shortId } from "./util.js";

// While a job runs the server answers GET .../results with the results so far (a looping
// job: its latest complete pass). On 409 (queued, nothing tracked yet) it is asked again later.
const LIVE_REFRESH_MS = 1000;
const RETRY_MS = 3000;
const FALLBACK_FPS = 25;  // only until the job's video is known (it is asked for at once)
// A live stream job is followed with ?since= (only the frames tracked since the last read)
// and kept to a bounded window here too: the server's (--stream-window-frames), at most
// STREAM_WINDOW_MAX. Its pictures are the server's newest STREAM_PICTURES frames only.
const STREAM_REFRESH_MS = 500;
export const STREAM_WINDOW_MAX = 3000;
const STREAM_PICTURES = 64;

const R = () => getState().review;
const setReview = (patch) => update({ review: { ...R(), ...patch } });
const openJobOf = (s) => s.jobs.get(s.review.jobId) || null;

// The play clock: a service, driven by the store (fps, frame count, video) -----------------

const ring = new FrameRing();
const player = new Player({
  ring,
  draw: frameDrawn,
  state: (playing) => {
    setReview({ playing });
    if (!playing) update({ playStats: player.stats() });
  },
  gaveUp: (index) => setReview({ note: { text: `Paused: frame ${index} did not arrive from the server.`, kind: "error" } }),
});

/** Keep the clock's rate, length and video in step with the state, whatever arrived first. */
function syncPlayer(s) {
  const video = reviewVideo(s);
  if (!video) return;
  const count = reviewFrameCount(s);
  ring.setVideo(video.video_id, count);
  ring.has = streamPictures(s);
  player.count = count;
  player.fps = video.fps > 0 ? video.fps : FALLBACK_FPS;
}
subscribe(syncPlayer);

let picturesOf = null;
let pictures = null;

/** For a live stream, which frames the server has a picture of (tracked, and among the
 * newest); null for a clip (every frame). */
function streamPictures(s) {
  const job = s.jobs.get(s.review.jobId);
  const doc = s.review.docFor === s.review.jobId ? s.review.doc : null;
  if (!isStream(job) || !doc) return null;
  if (!ACTIVE.has(job.status)) return () => false;  // its pictures went with it
  if (picturesOf !== doc) {
    picturesOf = doc;
    const numbers = new Set(doc.frames.slice(-STREAM_PICTURES).map((f) => f.frame));
    pictures = (index) => numbers.has(index);
  }
  return pictures;
}

function frameDrawn(index, image) {
  setReview(image ? { frame: index, image, imageIndex: index } : { frame: index });
  if (player.playing) renderNow();  // inside the clock's animation frame: draw it in this one
}

function showFrame(index) {
  syncPlayer(getState());
  player.seek(index);
}

// Opening a job ---------------------------------------------------------------------------

/** The job list arrived for the first time: open the job the address names, else the newest. */
export function firstList(list) {
  if (openFromAddress({ focus: true })) return;
  if (!R().jobId && list.length) openJob(list[0].job_id, { focus: false });
}

/** Open the job, frame and track the address names, if the server has that job. */
export function openFromAddress({ focus }) {
  const wanted = parseHash(window.location.hash);
  if (!wanted.job || !getState().jobs.has(wanted.job)) return false;
  openJob(wanted.job, { focus, frame: wanted.frame, track: wanted.track });
  return true;
}

/** Open a job's results; `frame` and `track` (e.g. from the address) pick the view. */
export async function openJob(jobId, { focus = true, frame = null, track = null } = {}) {
  const job = getState().jobs.get(jobId);
  if (!job) return;
  if (R().jobId !== jobId) {
    player.pause();
    correct.reset();
    setReview({
      jobId, doc: null, docFor: null, docFinal: false, shown: null, image: null, imageIndex: -1,
      userMoved: false, selected: null, note: null, liveAt: 0,
      // A running job opens at its newest tracked frame and follows it.
      frame: ACTIVE.has(job.status) ? Math.max(0, job.frames_done - 1) : 0,
    });
  }
  if (frame !== null) setReview({ frame, userMoved: true });
  if (track !== null) setReview({ selected: track });
  if (focus) setReview({ focus: (R().focus || 0) + 1 });
  fetchVideo(job.video_id);
  await load();
}

function setDoc(doc, jobId, final) {
  const shown = correct.displayDoc(doc);
  const selected = R().selected;
  const keep = selected === null || (shown && shown.tracks.some((t) => t.id === selected)) ||
    (shown && shown.frames.some((f) => f.tracks.some((t) => t.id === selected)));
  setReview({ doc, docFor: jobId, docFinal: final, shown, selected: keep ? selected : null });
}

/** The open correction changed what is shown (kept, set aside): derive it again. */
export function correctionChanged() {
  const r = R();
  setReview({ shown: correct.displayDoc(r.doc) });
}

let loading = null;

async function load() {
  const job = openJobOf(getState());
  if (!job) return;
  if (ACTIVE.has(job.status)) {
    showFrame(R().frame);
    await loadLive(job);
    return;
  }
  if (R().docFor === job.job_id && R().docFinal) { showFrame(R().frame); return; }
  if (loading === job.job_id) return;
  loading = job.job_id;
  try {
    const doc = await api(`/api/jobs/${job.job_id}/results`);
    if (R().jobId !== job.job_id) return;  // another job was opened meanwhile
    setDoc(doc, job.job_id, true);
    const partial = doc.complete === false ? ` Partial results: the job stopped after ${plural(doc.frames.length, "frame")}.` : "";
    const from = doc.start_frame ? ` Tracked from frame ${doc.start_frame}.` : "";
    setReview({ note: { text: `${job.status === "done" ? "Done." : `Job ${job.status}.`}${partial}${from}`, kind: "" } });
    // Watched it run: now browse it from the start (a stream's: its window's first frame).
    if (!R().userMoved) setReview({ frame: isStream(job) && doc.frames.length ? doc.frames[0].frame : 0 });
    correct.jobOpened();
  } catch (error) {
    if (R().jobId === job.job_id) setReview({ note: refusal("Loading the results", error) });
  } finally {
    loading = null;
  }
  if (R().jobId === job.job_id) showFrame(Math.min(R().frame, reviewFrameCount(getState()) - 1));
}

/** A live stream's window so far with the frames of `fresh` (read with ?since=) added, cut to
 * the server's window and to STREAM_WINDOW_MAX frames. The rest of `fresh` (tracks, changes,
 * gaps, counters) describes the whole window and replaces the old. */
export function mergeWindow(previous, fresh) {
  let frames = previous ? previous.frames.concat(fresh.frames.filter((f) => f.frame >= (previous.next_since || 0)))
                        : fresh.frames;
  const window = fresh.window || {};
  if (window.first_frame !== null && window.first_frame !== undefined) {
    frames = frames.filter((f) => f.frame >= window.first_frame);
  }
  const limit = Math.min(STREAM_WINDOW_MAX, window.frames || STREAM_WINDOW_MAX);
  if (frames.length > limit) frames = frames.slice(frames.length - limit);
  return { ...fresh, frames };
}

let streamLoading = null;

async function loadStream(job) {
  if (streamLoading === job.job_id) return;
  streamLoading = job.job_id;
  setReview({ liveAt: Date.now() });
  try {
    const r = R();
    const previous = r.docFor === job.job_id && r.doc && r.doc.live ? r.doc : null;
    const query = previous ? `?since=${previous.next_since}` : "";
    const fresh = await api(`/api/jobs/${job.job_id}/results${query}`);
    const now = openJobOf(getState());
    if (R().jobId !== job.job_id || !now || !ACTIVE.has(now.status)) return;
    const doc = mergeWindow(R().docFor === job.job_id && R().doc && R().doc.live ? R().doc : null, fresh);
    setDoc(doc, job.job_id, false);
    retuneSettled();
    const w = doc.window || {};
    const st = doc.stream || {};
    const gaps = doc.gaps_total ? `, ${plural(doc.gaps_total, "gap")} (reconnected ${st.reconnects || 0}×)` : "";
    setReview({ note: { kind: "", text: `Live stream: ${plural(doc.frames_done, "frame")} tracked, ` +
      `${st.dropped_frames || 0} dropped while tracking was busy or paused${gaps}; frames ${w.first_frame ?? "–"}` +
      `–${w.last_frame ?? "–"} kept (${doc.frames.length} here).${st.connected === false ? " Reconnecting…" : ""}` } });
    followNewest();
  } catch (error) {
    setReview({ liveAt: Date.now() + RETRY_MS });
    if (!R().doc) setReview({ note: refusal("Following the stream", error) });
  } finally {
    if (streamLoading === job.job_id) streamLoading = null;
  }
}

async function loadLive(job) {
  if (isStream(job)) { await loadStream(job); return; }
  setReview({ liveAt: Date.now() });
  try {
    const doc = await api(`/api/jobs/${job.job_id}/results`);
    const now = openJobOf(getState());
    if (R().jobId !== job.job_id || !now || !ACTIVE.has(now.status)) return;
    setDoc(doc, job.job_id, false);
    retuneSettled();
    if (job.loop) setReview({ liveAt: Date.now() + RETRY_MS });  // a new pass comes every few seconds at most
    setReview({ note: { kind: "", text: job.loop
      ? `This job loops over the clip until it is cancelled; shown: its latest complete pass (${doc.frames.length} frames).`
      : `Tracking… results so far (${plural(doc.frames.length, "frame")}); they update while it runs.` } });
    followNewest();
  } catch (error) {
    if (error.status === 409) setReview({ liveAt: Date.now() + RETRY_MS });
    if (!R().doc) {
      setReview({ note: { kind: "", text: job.loop
        ? "This job loops over the clip until it is cancelled (the live viewer below shows it); its results are available once it stops."
        : "Tracking… boxes appear here as the results come in. Meanwhile you can step through the frames tracked so far." } });
    }
  }
}

/** A running job: show its newest frame unless the user went to another one. */
function followNewest() {
  const count = reviewFrameCount(getState());
  if (player.playing) return;
  if (!R().userMoved && R().frame !== count - 1) showFrame(count - 1);
  else if (R().frame > count - 1) showFrame(count - 1);
}

/** The job list changed: keep the open results in step. */
export function jobsChanged() {
  const s = getState();
  const job = openJobOf(s);
  if (!job) return;
  if (ACTIVE.has(job.status)) {
    const every = isStream(job) ? STREAM_REFRESH_MS : LIVE_REFRESH_MS;
    if (Date.now() - (s.review.liveAt || 0) >= every) loadLive(job);
    followNewest();
  } else if (!(s.review.docFor === job.job_id && s.review.docFinal)) {
    load();
  }
  retuneSettled();
}

// Frames and tracks -------------------------------------------------------------------------

/** A frame the user asked for (so a running job's newest frame is no longer followed). */
export function seek(index) {
  if (!R().jobId) return;
  const count = reviewFrameCount(getState());
  setReview({ userMoved: true });
  showFrame(Math.max(0, Math.min(count - 1, Math.round(index))));
}

export const step = (delta) => seek(ring.nearestPicture(R().frame + delta, Math.sign(delta) || 1));

export function togglePlay() {
  if (!R().jobId) return;
  setReview({ userMoved: true });
  syncPlayer(getState());
  player.toggle();
}

export const pause = () => player.pause();

/** [first, last] frame of track `id` in the shown results (any state), or null. */
export function spanOf(shown, id) {
  let first = null;
  let last = null;
  for (const f of shown ? shown.frames : []) {
    if (!f.tracks.some((t) => t.id === id)) continue;
    if (first === null) first = f.frame;
    last = f.frame;
  }
  return first === null ? null : [first, last];
}

export function trackIds(shown) {
  const ids = new Set();
  for (const f of shown ? shown.frames : []) for (const t of f.tracks) ids.add(t.id);
  return [...ids].sort((a, b) => a - b);
}

/** Select track `id` (null: none); with `seek`, go to its first frame if it is not on screen. */
export function selectTrack(id, { seekInto = false } = {}) {
  setReview({ selected: id });
  const span = id === null ? null : spanOf(R().shown, id);
  if (seekInto && span && (R().frame < span[0] || R().frame > span[1])) seek(span[0]);
}

/** Up / Down: the previous / next track. */
export function selectAdjacent(delta) {
  const ids = trackIds(R().shown);
  if (!ids.length) return;
  const at = ids.indexOf(R().selected);
  const next = at < 0 ? (delta > 0 ? 0 : ids.length - 1) : Math.max(0, Math.min(ids.length - 1, at + delta));
  selectTrack(ids[next]);
}

/** Home / End: the selected track's first / last frame (the clip's without a selection). */
export function seekEdge(end) {
  const r = R();
  const span = r.selected !== null ? spanOf(r.shown, r.selected) : null;
  const count = reviewFrameCount(getState());
  seek(end ? (span ? span[1] : count - 1) : (span ? span[0] : 0));
}

export const setMinFitness = (value) => setReview({ minFitness: Number(value) || 0 });
export const setShowLost = (on) => setReview({ showLost: Boolean(on) });
export const setShowIds = (on) => setReview({ showIds: Boolean(on) });

// Downloads, cancel, viewer ------------------------------------------------------------------

const SUFFIX = { json: "json", mot: "mot.txt", cvat: "cvat.xml", coco: "coco.json", yolo: "yolo.zip" };

/** The URL of the open job's results in `format` ("json" for the results document). */
export function exportUrl(jobId, format) {
  return format === "json" ? `/api/jobs/${jobId}/results` : `/api/jobs/${jobId}/export?format=${format}`;
}

export async function downloadResults(format) {
  const jobId = R().jobId;
  if (!jobId || !R().doc) return;
  try {
    await saveDownload({ url: exportUrl(jobId, format), name: `psotrack-${shortId(jobId)}.${SUFFIX[format]}` });
    update({ downloadMessage: null });
  } catch (error) {
    update({ downloadMessage: refusal(`Downloading the ${format} file`, error) });
  }
}

export async function openInViewer() {
  const s = getState();
  if (!s.review.doc || !s.viewer.enabled) return;
  player.pause();
  const jobId = s.review.jobId;
  try {
    const answer = await api(`/api/jobs/${jobId}/replay`, { method: "POST", body: { frame: s.review.frame } });
    noteJob(answer.job.job_id, { kind: "replay", of: jobId, frame: answer.frame });
    jobKnown(answer.job);
    update({ replayMessage: { kind: "ok", text: `Replaying job ${shortId(jobId)} exactly (its seed and parameters) up to ` +
      `frame ${answer.frame} as job ${shortId(answer.job.job_id)}; the viewer below pauses there. ` +
      "Step, resume or cancel it from the viewer or the job list." }, viewerFocus: (s.viewerFocus || 0) + 1 });
  } catch (error) {
    update({ replayMessage: refusal("Opening the viewer at this frame", error) });
  }
}

// Retuning a running job ----------------------------------------------------------------------

const retune = () => getState().retune;
const setRetune = (patch) => update({ retune: { ...retune(), ...patch } });

export const chooseRetuneParam = (name) => setRetune({ name, message: null });

function parseValue(info, text) {
  if (info.type === "bool") {
    if (/^(true|1|yes|on)$/i.test(text)) return true;
    if (/^(false|0|no|off)$/i.test(text)) return false;
    return text;
  }
  if (info.type !== "str" && text !== "" && Number.isFinite(Number(text))) return Number(text);
  return text;  // the server's 422 says what is allowed
}

/** The value of `name` in force for the open job: a change just sent, else what the server says. */
export function valueInForce(s, name) {
  const job = openJobOf(s);
  if (!job) return undefined;
  const pending = s.retune.pending.filter((p) => p.jobId === job.job_id && p.name === name);
  if (pending.length) return pending[pending.length - 1].to;
  return job.params ? job.params[name] : undefined;
}

/** PATCH /api/jobs/{id}/params: applied by the tracker from its next frame on. The page shows
 * the new value and lists the change at once; the results confirm the frame it applied from. */
export async function sendRetune(text) {
  const s = getState();
  const job = openJobOf(s);
  const info = s.catalog && s.catalog.params.find((p) => p.name === s.retune.name);
  if (!job || !info) return;
  const from = valueInForce(s, info.name);
  // The frames done when it was sent: the tracker applies it at that frame or a later one. The
  // count known when the answer came could be past the frame it applied at (events overtake
  // the answer), and the results' change would then never settle the pending line.
  const sentAt = job.frames_done;
  try {
    const answer = await api(`/api/jobs/${job.job_id}/params`, {
      method: "PATCH", body: { [info.name]: parseValue(info, text.trim()) },
    });
    const to = answer.params[info.name];
    setRetune({
      message: { text: `${info.name} = ${to} from the next frame on.`, kind: "ok", invalid: false },
      pending: [...retune().pending, { jobId: job.job_id, name: info.name, from, to, frame: sentAt }],
    });
  } catch (error) {
    setRetune({ message: { ...refusal(`Retuning ${info.name}`, error), invalid: true } });
  }
}

/** Forget the changes sent once the results list them (or the job ended). */
function retuneSettled() {
  const s = getState();
  const pending = s.retune.pending.filter((p) => {
    const job = s.jobs.get(p.jobId);
    if (!job || !ACTIVE.has(job.status)) return false;
    if (s.review.docFor !== p.jobId || !s.review.doc) return true;
    return !(s.review.doc.param_changes || []).some((c) => c.frame >= p.frame && c.params[p.name] === p.to);
  });
  if (pending.length !== s.retune.pending.length) setRetune({ pending });
}

