// Correcting a track: draw a box on frame N for an existing track or a new one, and the
// tracker is run again from N seeded with it, as a new job over the same video
// (POST /api/jobs with `init` and `start_frame`). Old and new boxes are shown together
// until one is kept; the choice is remembered (localStorage), and a kept correction gives
// the merged results document (old frames before N, the new run's from N for that id).

import { api } from "./api.js";
import { paramsAt } from "./trackpanel.js";
import { $, ACTIVE, el, shortId } from "./util.js";

const POLL_MS = 300;
const key = (jobId) => `psotrack-correction:${jobId}`;

// {jobId (the corrected job), job_id (the new run), track_id, new_track, from_frame, box,
//  kept: null | true | false, doc (the new run's results), status}
let correction = null;
let drawing = null;   // {from: [x, y], box} while the user drags
let hooks = null;

/**
 * `old` with track `trackId` replaced from frame `fromFrame` on by track `newTrackId` of
 * `fresh` (the same as core.exports.merge_correction). A new document; inputs unchanged.
 */
export function mergeCorrection(old, fresh, { trackId, fromFrame, newTrackId = 1 }) {
  const replacement = new Map();
  for (const f of fresh.frames) {
    if (f.frame < fromFrame) continue;
    replacement.set(f.frame, f.tracks.filter((t) => t.id === newTrackId).map((t) => ({ ...t, id: trackId })));
  }
  const frames = old.frames.map((f) => {
    let tracks = f.tracks.map((t) => ({ ...t }));
    if (f.frame >= fromFrame) {
      tracks = tracks.filter((t) => t.id !== trackId).concat(replacement.get(f.frame) || []);
      replacement.delete(f.frame);
    }
    return { frame: f.frame, tracks };
  });
  for (const [frame, tracks] of replacement) frames.push({ frame, tracks });
  frames.sort((a, b) => a.frame - b.frame);
  const spans = new Map();
  for (const f of frames) {
    for (const t of f.tracks) {
      if (t.state !== "tracked") continue;
      const s = spans.get(t.id) || [f.frame, f.frame];
      spans.set(t.id, [Math.min(s[0], f.frame), Math.max(s[1], f.frame)]);
    }
  }
  const tracks = [...spans.entries()].sort((a, b) => a[0] - b[0]).map(([id, [a, b]]) => ({ id, first_frame: a, last_frame: b }));
  return { ...old, frames, tracks, corrections: [...(old.corrections || []), { track_id: trackId, from_frame: fromFrame }] };
}

/** Another job is opened: forget the shown correction (a stored one comes back with it). */
export function reset() {
  drawing = null;
  correction = null;
  $("frame-canvas").classList.remove("drawing");
  $("correct-cancel").hidden = true;
  message("");
  renderCompare();
}

/** The correction shown for the open job, or null. */
export const current = () => correction;

/** The document to show: the merged one once a correction is kept, else `doc`. */
export function displayDoc(doc) {
  if (!doc || !correction || correction.kept !== true || !correction.doc) return doc;
  return mergeCorrection(doc, correction.doc, { trackId: correction.track_id, fromFrame: correction.from_frame });
}

/** The new run's boxes on `frame` while old and new are compared, as [{id, box, fitness, state}]. */
export function overlayAt(frame) {
  if (!correction || correction.kept !== null || !correction.doc) return [];
  const f = correction.doc.frames.find((x) => x.frame === frame);
  return f ? f.tracks.filter((t) => t.id === 1).map((t) => ({ ...t, id: correction.track_id })) : [];
}

/** The box being drawn, in video pixels, or null. */
export function drawnBox() {
  if (drawing && drawing.box) return drawing.box;
  if (correction && !correction.doc && correction.box) return correction.box;  // while it re-tracks
  return null;
}

/** hooks: {view() -> {jobId, job, doc, frame, video, selected}, redraw(), seek(frame), pause(),
 *  changed() (the shown document changed), jobCreated(job)} */
export function initCorrect(h) {
  hooks = h;
  $("correct-draw").addEventListener("click", startDrawing);
  $("correct-cancel").addEventListener("click", stopDrawing);
  $("correct-keep").addEventListener("click", () => choose(true));
  $("correct-discard").addEventListener("click", () => choose(false));
  $("correct-undo").addEventListener("click", undoChoice);
  for (const link of $("corrected-downloads").querySelectorAll("a[data-format]")) {
    link.addEventListener("click", (event) => { event.preventDefault(); exportCorrected(link.dataset.format); });
  }
  const canvas = $("frame-canvas");
  canvas.addEventListener("pointerdown", (event) => {
    if (!drawing) return;
    const p = pointOf(event);
    if (!p) return;
    canvas.setPointerCapture(event.pointerId);
    drawing.from = p;
    drawing.box = null;
    event.preventDefault();
  });
  canvas.addEventListener("pointermove", (event) => {
    if (!drawing || !drawing.from) return;
    const p = pointOf(event);
    if (!p) return;
    const [x0, y0] = drawing.from;
    drawing.box = [Math.min(x0, p[0]), Math.min(y0, p[1]), Math.abs(p[0] - x0), Math.abs(p[1] - y0)];
    hooks.redraw();
  });
  const end = (event) => {
    if (!drawing || !drawing.from) return;
    if (canvas.hasPointerCapture(event.pointerId)) canvas.releasePointerCapture(event.pointerId);
    const box = drawing.box && drawing.box.map((v) => Math.round(v));
    drawing.from = null;
    if (!box || box[2] < 2 || box[3] < 2) { drawing.box = null; hooks.redraw(); return; }  // a click
    submit(box);
  };
  canvas.addEventListener("pointerup", end);
  canvas.addEventListener("pointercancel", end);
}

function pointOf(event) {
  const canvas = $("frame-canvas");
  const rect = canvas.getBoundingClientRect();
  const v = hooks.view().video;
  if (!v || rect.width === 0) return null;
  const x = ((event.clientX - rect.left) / rect.width) * v.width;
  const y = ((event.clientY - rect.top) / rect.height) * v.height;
  return [Math.min(v.width, Math.max(0, x)), Math.min(v.height, Math.max(0, y))];
}

function message(text, kind = "") {
  const node = $("correct-message");
  node.textContent = text;
  node.className = `message ${kind}`;
}

/** The open job changed or its results arrived: fill the track choice, restore a stored correction. */
export async function jobOpened() {
  const { jobId, job, doc, selected } = hooks.view();
  const select = $("correct-track");
  const ids = doc ? doc.tracks.map((t) => t.id) : [];
  const next = ids.length ? Math.max(...ids) + 1 : 1;
  const previous = select.value;
  select.replaceChildren(...ids.map((id) => el("option", { value: String(id), text: `track ${id}` })),
    el("option", { value: `new:${next}`, text: `a new track (id ${next})` }));
  select.value = selected !== null && ids.includes(selected) ? String(selected) : (previous && [...select.options].some((o) => o.value === previous) ? previous : select.options[0].value);
  const usable = Boolean(doc) && !ACTIVE.has(job.status);
  $("correct-draw").disabled = !usable;
  if (!usable) message(doc ? "Corrections can be made once the job has ended." : "");
  if (correction && correction.jobId === jobId) return;
  stopDrawing();
  correction = null;
  renderCompare();
  const stored = JSON.parse(localStorage.getItem(key(jobId)) || "null");
  if (!stored || !doc) return;
  correction = { ...stored, jobId, doc: null, status: "loading" };
  await follow();
}

/** Follow the selected track in the choice (the page's selection changed). */
export function trackSelected(id) {
  const select = $("correct-track");
  if (id !== null && [...select.options].some((o) => o.value === String(id))) select.value = String(id);
}

function startDrawing() {
  const { doc, job } = hooks.view();
  if (!doc || ACTIVE.has(job.status)) return;
  hooks.pause();
  drawing = { from: null, box: null };
  $("frame-canvas").classList.add("drawing");
  $("frame-canvas").scrollIntoView({ block: "center" });
  $("correct-cancel").hidden = false;
  $("correct-draw").disabled = true;
  const target = $("correct-track").value;
  message(`Drag on the frame to draw ${target.startsWith("new:") ? "the new track's" : `track ${target}'s`} box on frame ${hooks.view().frame}.`);
}

function stopDrawing() {
  drawing = null;
  $("frame-canvas").classList.remove("drawing");
  $("correct-cancel").hidden = true;
  if (hooks) {
    const { doc, job } = hooks.view();
    $("correct-draw").disabled = !doc || ACTIVE.has(job.status);
    hooks.redraw();
  }
}

async function submit(box) {
  const { jobId, job, doc, frame } = hooks.view();
  const target = $("correct-track").value;
  const isNew = target.startsWith("new:");
  const trackId = Number(isNew ? target.slice(4) : target);
  stopDrawing();
  correction = { jobId, job_id: null, track_id: trackId, new_track: isNew, from_frame: frame, box, kept: null, doc: null, status: "submitting" };
  hooks.redraw();
  message(`Re-tracking ${isNew ? "a new track" : `track ${trackId}`} from frame ${frame} with the box [${box.join(", ")}]…`);
  try {
    const created = await api("/api/jobs", { method: "POST", body: {
      video_id: job.video_id, preset: job.preset, params: paramsAt(doc, frame), init: box, start_frame: frame } });
    correction.job_id = created.job_id;
    remember();
    hooks.jobCreated(created);
    await follow();
  } catch (error) {
    message(`The correction could not be started: ${error.detail}`, "error");
    correction = null;
    hooks.redraw();
  }
}

function remember() {
  if (!correction || !correction.job_id) return;
  const { job_id, track_id, new_track, from_frame, box, kept } = correction;
  localStorage.setItem(key(correction.jobId), JSON.stringify({ job_id, track_id, new_track, from_frame, box, kept }));
}

/** Wait for the correction's job to end, then load its results. */
async function follow() {
  const mine = correction;
  for (;;) {
    if (correction !== mine) return;
    let job;
    try {
      job = await api(`/api/jobs/${mine.job_id}`);
    } catch (error) {
      if (error.status === 404) {  // the server forgot it: so does the page
        localStorage.removeItem(key(mine.jobId));
        correction = null;
        message("");
        renderCompare();
        hooks.redraw();
      } else message(`The correction's job: ${error.detail}`, "error");
      return;
    }
    if (!ACTIVE.has(job.status)) {
      if (job.status !== "done") { message(`The correction's job ${shortId(job.job_id)} ended ${job.status}: ${job.error || ""}`, "error"); return; }
      break;
    }
    mine.status = "running";
    message(`Re-tracking from frame ${mine.from_frame}: job ${shortId(mine.job_id)}, ${job.frames_done} / ${job.frames_total} frames…`);
    await new Promise((resolve) => setTimeout(resolve, POLL_MS));
  }
  try {
    mine.doc = await api(`/api/jobs/${mine.job_id}/results`);
  } catch (error) {
    message(`The correction's results: ${error.detail}`, "error");
    return;
  }
  if (correction !== mine) return;
  mine.status = "compare";
  renderCompare();
  hooks.changed();
  if (mine.kept === null) hooks.seek(mine.from_frame);
}

function renderCompare() {
  const c = correction;
  const comparing = Boolean(c && c.doc);
  $("correct-compare").hidden = !comparing;
  $("corrected-downloads").hidden = !(comparing && c.kept === true);
  if (!comparing) return;
  const who = c.new_track ? `new track ${c.track_id}` : `track ${c.track_id}`;
  if (c.kept === null) {
    $("correct-legend").textContent = `Re-tracked ${who} from frame ${c.from_frame} (job ${shortId(c.job_id)}): ` +
      "the new boxes are drawn white with “new”, the old ones in the track's colour. Keep one:";
    message("");
  } else {
    $("correct-legend").textContent = c.kept
      ? `Kept: ${who} from frame ${c.from_frame} comes from job ${shortId(c.job_id)}; the results shown and the corrected download are merged.`
      : `Kept the original ${who} (the re-run from frame ${c.from_frame}, job ${shortId(c.job_id)}, is set aside).`;
  }
  $("correct-keep").hidden = $("correct-discard").hidden = c.kept !== null;
  $("correct-undo").hidden = c.kept === null;
}

function choose(keep) {
  if (!correction || !correction.doc) return;
  correction.kept = keep;
  remember();
  renderCompare();
  hooks.changed();
}

/** The merged results as a download (a blob link), once a correction is kept. */
export function correctedDownload(doc) {
  const link = $("download-corrected");
  if (!correction || correction.kept !== true || !doc) return;
  const merged = displayDoc(doc);
  if (link.dataset.url) URL.revokeObjectURL(link.dataset.url);
  const url = URL.createObjectURL(new Blob([JSON.stringify(merged)], { type: "application/json" }));
  link.dataset.url = url;
  link.href = url;
  link.setAttribute("download", `psotrack-${shortId(correction.jobId)}-corrected.json`);
}

/** The merged results in an export format: POST /api/exports with the document, saved as a file. */
async function exportCorrected(format) {
  const { doc, job } = hooks.view();
  if (!correction || correction.kept !== true || !doc) return;
  const name = `psotrack-${shortId(correction.jobId)}-corrected`;
  // YOLO: the server puts the job's frames in the zip when it is told the video.
  const video = format === "yolo" && job && job.video_id ? `&video_id=${encodeURIComponent(job.video_id)}` : "";
  try {
    const response = await api(`/api/exports?format=${format}&name=${name}${video}`, { method: "POST", body: displayDoc(doc), raw: true });
    const disposition = response.headers.get("Content-Disposition") || "";
    const file = (disposition.match(/filename="([^"]+)"/) || [])[1] || `${name}.${format}`;
    const url = URL.createObjectURL(await response.blob());
    const a = el("a", { href: url, download: file });
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10_000);
  } catch (error) {
    message(`The export failed: ${error.detail}`, "error");
  }
}

/** Forget the choice (old and new are compared again). */
export function undoChoice() {
  if (!correction) return;
  correction.kept = null;
  remember();
  renderCompare();
  hooks.changed();
}
