// Correcting a track: draw a box on frame N for an existing track or a new one, and the
// tracker runs again from N seeded with it, as a new job over the same video (POST /api/jobs
// with `init` and `start_frame`). Old and new boxes are shown together until one is kept;
// the choice is remembered (localStorage), and a kept correction gives the merged results
// document, merged by the server (`GET /api/jobs/{id}/results?corrected_by=…&track_id=…`, the
// one correction merge). These are actions (they write the store's `correction`, `drawing`
// and `correctMessage`).

import { api, saveBlob, saveDownload } from "./api.js";
import { jobKnown, noteJob } from "./actions.js";
import { correctionChanged, pause, seek } from "./review.js";
import { getState, update } from "./store.js";
import { paramsAt } from "./trackpanel.js";
import { ACTIVE, refusal, shortId } from "./util.js";

const key = (jobId) => `psotrack-correction:${jobId}`;

// state.correction: {jobId (the corrected job), job_id (the new run), track_id, new_track,
// from_frame, box, kept: null | true | false, doc (the new run's results), merged (the
// corrected job's results with it merged in, from the server), status}

const correction = () => getState().correction;
const setCorrection = (c) => update({ correction: c });
const patchCorrection = (patch) => setCorrection({ ...correction(), ...patch });
function say(message) {
  const now = getState().correctMessage;
  if (now === message || (now && message && now.text === message.text && now.kind === message.kind)) return;
  update({ correctMessage: message });
}

/** The document to show: the merged one once a correction is kept, else `doc`. */
export function displayDoc(doc, c = correction()) {
  if (!doc || !c || c.kept !== true || !c.merged) return doc;
  return c.merged;
}

/** The new run's boxes on `frame` while old and new are compared, as [{id, box, fitness, state}]. */
export function overlayAt(c, frame) {
  if (!c || c.kept !== null || !c.doc) return [];
  const f = c.doc.frames.find((x) => x.frame === frame);
  return f ? f.tracks.filter((t) => t.id === 1).map((t) => ({ ...t, id: c.track_id })) : [];
}

/** The box being drawn (or re-tracked), in video pixels, or null. */
export function drawnBox(s) {
  if (s.drawing && s.drawing.box) return s.drawing.box;
  if (s.correction && !s.correction.doc && s.correction.box) return s.correction.box;
  return null;
}

/** Another job is opened: forget the shown correction (a stored one comes back with it). */
export function reset() {
  update({ correction: null, drawing: null, correctMessage: null, correctTarget: null });
}

export const chooseTarget = (value) => update({ correctTarget: value });

/** The open job's final results arrived: restore its stored correction, if any. */
export function jobOpened() {
  const s = getState();
  const jobId = s.review.jobId;
  if (s.correction && s.correction.jobId === jobId) return;
  update({ correction: null, drawing: null });
  const stored = JSON.parse(localStorage.getItem(key(jobId)) || "null");
  if (!stored || !s.review.doc) return;
  setCorrection({ ...stored, jobId, doc: null, merged: null, status: "waiting" });
  jobsChanged();
}

export function startDrawing() {
  const s = getState();
  const job = s.jobs.get(s.review.jobId);
  if (!s.review.doc || !job || ACTIVE.has(job.status)) return;
  pause();
  update({ drawing: { from: null, box: null } });
  const target = currentTarget(s);
  say({ kind: "", text: `Drag on the frame to draw ${target.startsWith("new:") ? "the new track's" : `track ${target}'s`} ` +
    `box on frame ${s.review.frame}.` });
}

export function stopDrawing() {
  update({ drawing: null, correctMessage: null });
}

/** The track choice: what the user picked, else the selected track, else the first. */
export function currentTarget(s) {
  const doc = s.review.doc;
  const ids = doc ? doc.tracks.map((t) => t.id) : [];
  const next = ids.length ? Math.max(...ids) + 1 : 1;
  const options = [...ids.map(String), `new:${next}`];
  if (s.correctTarget && options.includes(s.correctTarget)) return s.correctTarget;
  if (s.review.selected !== null && ids.includes(s.review.selected)) return String(s.review.selected);
  return options[0];
}

// Dragging the box: points in video pixels (the frame view maps the pointer).
export function dragStart(point) {
  if (getState().drawing) update({ drawing: { from: point, box: null } });
}

export function dragMove(point) {
  const d = getState().drawing;
  if (!d || !d.from) return;
  const [x0, y0] = d.from;
  update({ drawing: { ...d, box: [Math.min(x0, point[0]), Math.min(y0, point[1]), Math.abs(point[0] - x0), Math.abs(point[1] - y0)] } });
}

export function dragEnd() {
  const d = getState().drawing;
  if (!d || !d.from) return;
  const box = d.box && d.box.map((v) => Math.round(v));
  if (!box || box[2] < 2 || box[3] < 2) { update({ drawing: { from: null, box: null } }); return; }  // a click
  submit(box);
}

async function submit(box) {
  const s = getState();
  const { jobId, doc, frame } = s.review;
  const job = s.jobs.get(jobId);
  const target = currentTarget(s);
  const isNew = target.startsWith("new:");
  const trackId = Number(isNew ? target.slice(4) : target);
  update({ drawing: null });
  setCorrection({ jobId, job_id: null, track_id: trackId, new_track: isNew, from_frame: frame, box, kept: null, doc: null, merged: null, status: "submitting" });
  say({ kind: "", text: `Re-tracking ${isNew ? "a new track" : `track ${trackId}`} from frame ${frame} with the box [${box.join(", ")}]…` });
  try {
    const created = await api("/api/jobs", { method: "POST", body: {
      video_id: job.video_id, preset: job.preset, params: paramsAt(doc, frame), init: box, start_frame: frame } });
    patchCorrection({ job_id: created.job_id, status: "waiting" });
    noteJob(created.job_id, { kind: "correction", of: jobId, frame, trackId });
    remember();
    jobKnown(created);
  } catch (error) {
    say(refusal("Starting the correction", error));
    setCorrection(null);
  }
}

function remember() {
  const c = correction();
  if (!c || !c.job_id) return;
  const { job_id, track_id, new_track, from_frame, box, kept } = c;
  localStorage.setItem(key(c.jobId), JSON.stringify({ job_id, track_id, new_track, from_frame, box, kept }));
}

/** The job list changed: follow the correction's job; when it is done, load its results. */
export function jobsChanged() {
  const s = getState();
  const c = s.correction;
  if (!c || !c.job_id || c.doc || c.status !== "waiting" || !s.listed) return;
  const job = s.jobs.get(c.job_id);
  if (!job) {  // the server forgot it: so does the page
    localStorage.removeItem(key(c.jobId));
    update({ correction: null, correctMessage: null });
    return;
  }
  if (ACTIVE.has(job.status)) {
    say({ kind: "", text: `Re-tracking from frame ${c.from_frame}: job ${shortId(c.job_id)}, ${job.frames_done} / ${job.frames_total} frames…` });
    return;
  }
  if (job.status !== "done") {
    say({ kind: "error", text: `The correction's job ${shortId(job.job_id)} ended ${job.status}: ${job.error || ""}` });
    patchCorrection({ status: "failed" });
    return;
  }
  loadResults(c);
}

async function loadResults(c) {
  patchCorrection({ status: "loading" });
  let doc, merged;
  try {
    doc = await api(`/api/jobs/${c.job_id}/results`);
    merged = await api(`/api/jobs/${c.jobId}/results?corrected_by=${encodeURIComponent(c.job_id)}` +
                       `&track_id=${c.track_id}`);
  } catch (error) {
    say(refusal("Loading the correction's results", error));
    patchCorrection({ status: "failed" });
    return;
  }
  if (!correction() || correction().job_id !== c.job_id) return;
  patchCorrection({ doc, merged, status: "compare" });
  say(null);
  correctionChanged();
  if (correction().kept === null) seek(c.from_frame);
}

export function choose(keep) {
  if (!correction() || !correction().merged) return;
  patchCorrection({ kept: keep });
  remember();
  correctionChanged();
}

/** Forget the choice (old and new are compared again). */
export const undoChoice = () => choose(null);

/** The merged results as JSON, once a correction is kept. */
export function downloadCorrectedJson() {
  const s = getState();
  const c = s.correction;
  if (!c || c.kept !== true || !s.review.doc) return;
  const merged = displayDoc(s.review.doc);
  saveBlob(new Blob([JSON.stringify(merged)], { type: "application/json" }), `psotrack-${shortId(c.jobId)}-corrected.json`);
}

/** The merged results in an export format: POST /api/exports with the document. */
export async function exportCorrected(format) {
  const s = getState();
  const c = s.correction;
  const job = s.jobs.get(s.review.jobId);
  if (!c || c.kept !== true || !s.review.doc) return;
  const name = `psotrack-${shortId(c.jobId)}-corrected`;
  // YOLO: the server puts the job's frames in the zip when it is told the video.
  const video = format === "yolo" && job && job.video_id ? `&video_id=${encodeURIComponent(job.video_id)}` : "";
  try {
    await saveDownload({ url: `/api/exports?format=${format}&name=${name}${video}`, name: `${name}.${format}`,
                         method: "POST", body: displayDoc(s.review.doc) });
  } catch (error) {
    update({ downloadMessage: refusal(`Exporting the corrected results as ${format}`, error) });
  }
}
