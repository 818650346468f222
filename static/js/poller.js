// The one service that follows the server's jobs and emits job events to its listeners
// (actions.js is the only one): {type: "jobs", jobs} with the whole list after each fetch,
// {type: "job", job, previous} for each job that changed, {type: "ended", job} when one
// stops running.
//
// Transport: the server's event stream (GET /api/events, Server-Sent Events) while it is
// open: each job's status and progress (at most 4 a second) and parameters posted come as
// they happen, and GET /api/jobs is polled only every SAFETY_MS, so that nothing the stream
// does not say (a job removed) is missed for long. Without a stream (no EventSource, a token
// set: EventSource cannot send the header, or the stream broke) GET /api/jobs is polled on
// a cadence that follows what runs: a finite job running (or queued) every ACTIVE_MS, only
// looping jobs (the start-up demo) every LOOPING_MS, otherwise IDLE_MS; a hidden tab every
// HIDDEN_MS. A stream that the server closed (an error answer) is tried again after
// REOPEN_MS. `connect()` is the only place that knows the transport; both feed
// `receive(list)`, and the listeners do not know which one ran.

import { api, hasToken } from "./api.js";
import { ACTIVE } from "./util.js";

export const ACTIVE_MS = 400;
export const LOOPING_MS = 3000;
export const IDLE_MS = 5000;
export const HIDDEN_MS = 15000;
export const SAFETY_MS = 10000;
export const REOPEN_MS = 30000;
export const EVENTS_URL = "/api/events";

const listeners = new Set();
let known = new Map();   // job_id -> the last job seen
let timer = null;
let inflight = false;
let again = false;
let stream = null;       // the EventSource, while one is open or connecting
let streaming = false;   // the stream is open: polls are only the safety net
let listed = false;      // a first list came: stream events before it are dropped (it has them)

export function onJobEvent(listener) {
  listeners.add(listener);
  return () => listeners.delete(listener);
}

function emit(event) {
  for (const listener of listeners) listener(event);
}

/** A fresh job list: emit what changed. */
export function receive(list) {
  const next = new Map(list.map((job) => [job.job_id, job]));
  for (const job of list) receiveJob(job, { quiet: true });
  known = next;
  emit({ type: "jobs", jobs: list });
}

/** One job as the server now reports it (a list item, or the answer to an action on it). */
export function receiveJob(job, { quiet = false } = {}) {
  const previous = known.get(job.job_id) || null;
  if (!quiet) known = new Map(known).set(job.job_id, job);
  if (previous && JSON.stringify(previous) === JSON.stringify(job)) return;
  emit({ type: "job", job, previous });
  if (previous && ACTIVE.has(previous.status) && !ACTIVE.has(job.status)) emit({ type: "ended", job });
}

function cadence() {
  if (document.hidden) return HIDDEN_MS;
  if (streaming) return SAFETY_MS;
  const jobs = [...known.values()].filter((job) => ACTIVE.has(job.status));
  if (jobs.some((job) => !job.loop)) return ACTIVE_MS;
  return jobs.length ? LOOPING_MS : IDLE_MS;
}

async function poll() {
  timer = null;
  if (inflight) { again = true; return; }
  inflight = true;
  try {
    receive(await api("/api/jobs"));
    listed = true;
  } catch (_) {
    /* the header shows that the server is unreachable; try again later */
  } finally {
    inflight = false;
  }
  if (again) { again = false; pollSoon(); return; }
  schedule(cadence());
}

function schedule(ms) {
  if (timer !== null) clearTimeout(timer);
  timer = setTimeout(poll, ms);
}

/** Ask for the list now (a job was created or acted on). */
export function pollSoon() { schedule(0); }

// The event stream --------------------------------------------------------------------------

const byNewest = (a, b) => (a.created_at < b.created_at ? 1 : a.created_at > b.created_at ? -1 : 0);

/** A job from the stream: the list as known, with it in place (newest first, as listed). */
function streamed(job) {
  if (!listed) return;
  const list = [...known.values()].filter((j) => j.job_id !== job.job_id);
  list.unshift(job);
  receive(list.sort(byNewest));
}

function onStreamEvent(kind, data) {
  if (kind === "status" || kind === "progress") {
    streamed(data);
  } else if (kind === "params") {
    const job = known.get(data.job_id);
    if (job) streamed({ ...job, params: data.params });
  } else if (kind === "resync") {
    pollSoon();  // the server dropped events this page was too slow for
  }
}

function openStream() {
  if (stream || hasToken() || typeof EventSource === "undefined") return;
  const source = new EventSource(EVENTS_URL);
  stream = source;
  for (const kind of ["status", "progress", "params", "resync"]) {
    source.addEventListener(kind, (event) => {
      let data;
      try { data = JSON.parse(event.data); } catch (_) { return; }
      onStreamEvent(kind, data);
    });
  }
  source.addEventListener("open", () => {
    streaming = true;
    pollSoon();  // what changed while it was not open
  });
  source.addEventListener("error", () => {
    // Network trouble: EventSource reconnects by itself; an error answer (401, 503) closes it.
    const wasStreaming = streaming;
    streaming = false;
    if (source.readyState === EventSource.CLOSED) {
      stream = null;
      setTimeout(openStream, REOPEN_MS);
    }
    if (wasStreaming) pollSoon();
  });
}

/** Start following the server's jobs. */
export function connect() {
  document.addEventListener("visibilitychange", () => { if (!document.hidden) pollSoon(); });
  openStream();
  pollSoon();
}
