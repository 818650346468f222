// The one service that follows the server's jobs and emits job events to its listeners
// (actions.js is the only one): {type: "jobs", jobs} with the whole list after each fetch,
// {type: "job", job, previous} for each job that changed, {type: "ended", job} when one
// stops running.
//
// Transport: GET /api/jobs on a cadence that follows what runs. A finite job running (or
// queued) is polled every ACTIVE_MS, so the progress shown lags the server by at most that;
// when only looping jobs run (the start-up demo) every LOOPING_MS, and otherwise IDLE_MS,
// so an idle page goes quiet on the network. A hidden tab polls every HIDDEN_MS.
// The seam for a server-side event stream: `connect()` is the only place that knows the
// transport; a stream's job messages would go through `receive(list)` / `receiveJob(job)`,
// and the listeners would not change.

import { api } from "./api.js";
import { ACTIVE } from "./util.js";

export const ACTIVE_MS = 400;
export const LOOPING_MS = 3000;
export const IDLE_MS = 5000;
export const HIDDEN_MS = 15000;

const listeners = new Set();
let known = new Map();   // job_id -> the last job seen
let timer = null;
let inflight = false;
let again = false;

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

/** Start following the server's jobs. */
export function connect() {
  document.addEventListener("visibilitychange", () => { if (!document.hidden) pollSoon(); });
  pollSoon();
}
