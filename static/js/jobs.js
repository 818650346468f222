// 3. Following jobs: status, a progress bar with frames done and frames per second, and
// pause / resume / step / cancel. Polled every 500 ms while a job is queued or running.
// Rows are updated in place, so keyboard focus on their buttons survives the updates.

import { api } from "./api.js";
import { jobTitle, state } from "./state.js";
import { $, ACTIVE, el, fmt, formatTime, shortId } from "./util.js";

const POLL_ACTIVE_MS = 500;   // while a job is queued or running
const POLL_IDLE_MS = 4000;    // otherwise (jobs may also be started by the viewer or the CLI)

const rows = new Map();  // job_id -> {li, parts}
let timer = null;
let hooks = { open: () => {}, updated: () => {}, selected: () => null, firstList: () => {} };
let listedOnce = false;

/** open(jobId), updated() after each poll, selected() -> open job id, firstList(list). */
export function initJobs(callbacks) {
  hooks = { ...hooks, ...callbacks };
}

export function schedulePoll(ms) {
  if (timer !== null) clearTimeout(timer);
  timer = setTimeout(poll, ms);
}

async function poll() {
  timer = null;
  let list = null;
  try {
    list = await api("/api/jobs");
  } catch (_) { /* the header shows that the server is unreachable */ }
  if (list) {
    state.jobs = new Map(list.map((job) => [job.job_id, job]));
    render();
    hooks.updated();
    if (!listedOnce) {
      listedOnce = true;
      hooks.firstList(list);
    }
  }
  const active = list ? list.some((job) => ACTIVE.has(job.status)) : false;
  schedulePoll(active ? POLL_ACTIVE_MS : POLL_IDLE_MS);
}

/** A job the page just created (before the next poll lists it). */
export function addJob(job) {
  state.jobs.set(job.job_id, job);
  render();
  schedulePoll(0);
}

function makeRow(job) {
  const id = job.job_id;
  const button = (text, onclick, cls = "small") => el("button", { type: "button", class: cls, text, onclick });
  const parts = {
    title: el("strong", { class: "job-title" }),
    status: el("span", { class: "status" }),
    meta: el("span", { class: "job-meta" }),
    progress: el("progress", { id: `job-progress-${id}`, max: "1", value: "0", "aria-label": `Progress of job ${shortId(id)}` }),
    numbers: el("output", { for: `job-progress-${id}`, class: "job-numbers" }),
    error: el("p", { class: "message error job-error" }),
    open: button("Results", () => hooks.open(id)),
    pause: button("Pause", () => action(id, "pause")),
    resume: button("Resume", () => action(id, "resume")),
    step: button("Step", () => action(id, "step")),
    cancel: button("Cancel", () => action(id, "cancel"), "small danger"),
  };
  const li = el("li", { class: "job", "data-job-id": id },
    el("div", { class: "job-head" }, parts.title, parts.status),
    parts.meta,
    el("div", { class: "progress-row" }, parts.progress, parts.numbers),
    parts.error,
    el("div", { class: "job-actions" }, parts.open, parts.pause, parts.resume, parts.step, parts.cancel));
  return { li, parts };
}

export function render() {
  const list = $("job-list");
  const jobs = Array.from(state.jobs.values()).sort((a, b) => (a.created_at < b.created_at ? 1 : -1));
  $("jobs-empty").hidden = jobs.length > 0;
  const seen = new Set();
  jobs.forEach((job, index) => {
    seen.add(job.job_id);
    let row = rows.get(job.job_id);
    if (!row) {
      row = makeRow(job);
      rows.set(job.job_id, row);
    }
    update(row, job);
    if (list.children[index] !== row.li) list.insertBefore(row.li, list.children[index] || null);
  });
  for (const [id, row] of rows) {
    if (!seen.has(id)) { row.li.remove(); rows.delete(id); }
  }
}

function update({ li, parts }, job) {
  const status = job.paused && job.status === "running" ? "paused" : job.status;
  li.dataset.status = job.status;
  li.classList.toggle("selected", hooks.selected() === job.job_id);
  parts.title.textContent = jobTitle(job);
  parts.status.textContent = status;
  parts.status.className = `status status-${status}`;
  const mode = job.init ? `one box [${job.init.map((v) => Math.round(v)).join(", ")}]` : "all movers";
  parts.meta.textContent = `job ${shortId(job.job_id)} · ${job.preset} preset · ${mode} · started ${formatTime(job.created_at)}` +
    (job.loop ? ` · looping (pass ${job.passes + 1})` : "");
  parts.progress.value = Math.min(1, Math.max(0, job.progress || 0));
  parts.numbers.textContent = `${job.frames_done} / ${job.frames_total} frames · ${fmt(job.fps)} fps`;
  if (!parts.error.dataset.local) {
    parts.error.textContent = job.error || "";
    parts.error.hidden = !job.error;
  }
  const active = ACTIVE.has(job.status);
  parts.cancel.hidden = !active;
  parts.pause.hidden = !(job.status === "running" && !job.paused);
  parts.resume.hidden = !(job.status === "running" && job.paused);
  parts.step.hidden = job.status !== "running";
  parts.open.textContent = active ? "Watch" : "Results";
  parts.open.setAttribute("aria-label", `${active ? "Watch" : "Results of"} job ${shortId(job.job_id)} on ${jobTitle(job)}`);
}

export const cancelJob = (jobId) => action(jobId, "cancel");

async function action(jobId, what) {
  const row = rows.get(jobId);
  try {
    const job = what === "cancel" ? await api(`/api/jobs/${jobId}`, { method: "DELETE" })
                                  : await api(`/api/jobs/${jobId}/${what}`, { method: "POST" });
    state.jobs.set(job.job_id, job);
    if (row) delete row.parts.error.dataset.local;
    render();
    hooks.updated();
  } catch (error) {
    if (row) {  // e.g. 409: the job ended meanwhile
      row.parts.error.dataset.local = "1";
      row.parts.error.hidden = false;
      row.parts.error.textContent = error.detail;
      setTimeout(() => { delete row.parts.error.dataset.local; }, 4000);
    }
  }
  schedulePoll(0);
}
