// The page's one state. Actions (actions.js, review.js, correct.js) are the only writers,
// through `update(patch)`; views subscribe and draw from it. Renders are batched: however
// many updates happen, subscribers run once per animation frame, each with the state and the
// state it last saw. The play clock, which runs inside requestAnimationFrame, calls
// `renderNow()` so that the frame it advanced to is drawn in that same animation frame.

const initial = {
  server: { ok: null, text: "connecting…", version: "" },
  tokenNeeded: false,
  videos: null,          // GET /api/videos (null until it answers)
  videosError: "",
  videoMeta: {},         // video_id -> GET /api/videos/{id}, for a job opened before the list came
  catalog: null,         // GET /api/params
  catalogError: "",
  upload: null,          // {name, size, percent, phase: "sending" | "checking" | "done" | "failed"}
  uploadMessage: null,   // {text, kind}
  form: {
    videoId: "", preset: "default", values: {}, pace: false, box: null, boxInvalid: false,
    image: null, imageFor: "", imageError: "", error: "", errorField: "", busy: false,
  },
  jobs: new Map(),       // job_id -> GET /api/jobs item
  listed: false,         // the job list has been fetched once
  jobErrors: {},         // job_id -> the refusal of the last action on it
  jobNotes: {},          // job_id -> {kind: "correction" | "replay", of, frame, trackId}: the page
                         // started it (kept in localStorage); the job list labels it
  review: {
    jobId: null,
    doc: null,           // the job's results document (so far, while it runs)
    docFor: null,        // the job that doc belongs to
    shown: null,         // doc with a kept correction merged in: what is drawn
    frame: 0,            // the frame shown (0-based, as in the API)
    image: null,         // its decoded picture (null while it is on its way)
    imageIndex: -1,
    selected: null,      // the selected track id
    minFitness: 0,
    showLost: true,
    showIds: true,
    playing: false,
    userMoved: false,    // the user picked a frame: stop following a running job's newest one
    note: null,          // {text, kind}
    liveAt: 0,
  },
  playStats: null,       // the last play's stats (Player.stats()), published on the canvas
  retune: { name: "particles", message: null, pending: [] },  // pending: [{jobId, name, from, to, frame}]
  correction: null,      // see correct.js
  correctTarget: null,   // the track choice for a correction ("2", "new:3"), null: follow the selection
  correctMessage: null,
  drawing: null,         // {from, box} while a correction box is dragged
  downloadMessage: null,
  viewer: { enabled: null, url: "", asked: false },
  viewerFocus: 0,        // bumped to bring the viewer into view
  replayMessage: null,
};

let state = initial;
let rendered = initial;
const listeners = new Set();
let scheduled = false;

export const getState = () => state;

/** Shallow-merge `patch` into the state and schedule a render. */
export function update(patch) {
  state = { ...state, ...patch };
  if (!scheduled) {
    scheduled = true;
    // A hidden tab gets no animation frames; it still renders, slowly.
    if (document.hidden) setTimeout(renderNow, 100);
    else requestAnimationFrame(renderNow);
  }
}

/** Run the subscribers now if anything changed since they last ran. */
export function renderNow() {
  scheduled = false;
  if (state === rendered) return;
  const previous = rendered;
  rendered = state;
  for (const listener of listeners) listener(state, previous);
}

/** listener(state, previous) after every batch of updates; it runs once at once. */
export function subscribe(listener) {
  listeners.add(listener);
  listener(state, null);
  return () => listeners.delete(listener);
}

/** Whether any of `keys` of `slice(state)` differ from the previous state's (always, at first). */
export function changed(state, previous, slice, ...keys) {
  if (!previous) return true;
  const a = slice(state);
  const b = slice(previous);
  if (!keys.length) return a !== b;
  return keys.some((k) => a[k] !== b[k]);
}

// Derived values (pure) --------------------------------------------------------------------

/** A job over a live stream (POST /api/streams): no end, its video is `stream:<job_id>`. */
export const isStream = (job) => Boolean(job) && String(job.video_id || "").startsWith("stream:");

export const jobTitle = (job) => job.video_name || job.sample || job.video_id;

export function videoById(s, id) {
  return (s.videos || []).find((v) => v.video_id === id) || s.videoMeta[id] || null;
}

/** The open job's video: the list's entry (or fetched on its own), else what its results say,
 * else a guess (flagged `guessed`) until one of those arrives. */
export function reviewVideo(s) {
  const job = s.jobs.get(s.review.jobId);
  if (!job) return null;
  const known = videoById(s, job.video_id);
  if (known) return known;
  const doc = s.review.docFor === job.job_id ? s.review.doc : null;
  if (doc && doc.video && doc.video.width) {
    return { video_id: job.video_id, name: jobTitle(job), ...doc.video };
  }
  return { video_id: job.video_id, name: jobTitle(job), frames: job.frames_total, width: 640,
           height: 480, fps: 0, guessed: true };
}

/** Frames to browse: a finished job's whole clip, else up to the last one tracked. */
export function reviewFrameCount(s) {
  const job = s.jobs.get(s.review.jobId);
  if (!job) return 1;
  const doc = s.review.docFor === job.job_id ? s.review.doc : null;
  if (!doc) return Math.max(1, job.frames_done);
  const last = doc.frames.length ? doc.frames[doc.frames.length - 1].frame : 0;
  if (doc.complete === false || doc.in_progress) return last + 1;
  return Math.max(last + 1, (doc.video && doc.video.frames) || 0, 1);
}
