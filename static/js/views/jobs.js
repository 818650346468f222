// The job list (root: #jobs): status, a progress bar with frames done and frames per second,
// pause / resume / step / cancel, and what a job the page started is for (a correction of
// another job from frame N, a replay up to frame N). Rows are updated in place, so keyboard
// focus on their buttons survives the updates.

import { jobAction } from "../actions.js";
import * as review from "../review.js";
import { changed, isStream, jobTitle, subscribe } from "../store.js";
import { ACTIVE, el, fmt, formatTime, shortId } from "../util.js";

/** What the page knows a job is for, in words ("" for an ordinary job). */
export function jobLabel(s, job) {
  const note = s.jobNotes[job.job_id];
  const startFrame = job.start_frame;  // if the server lists it one day
  if (note && note.kind === "correction") {
    return `correction of job ${shortId(note.of)}: track ${note.trackId} from frame ${note.frame}`;
  }
  if (note && note.kind === "replay") return `replay of job ${shortId(note.of)} up to frame ${note.frame}`;
  if (Number.isInteger(startFrame) && startFrame > 0) return `from frame ${startFrame}`;
  return "";
}

/** A job's progress bar and numbers; a live stream has no end: frames tracked so far, and
 * the bar moves without a value. */
export function showProgress(bar, numbers, job) {
  if (isStream(job)) {
    bar.removeAttribute("value");
    numbers.textContent = `${job.frames_done} frames tracked · live stream · ${fmt(job.fps)} fps${job.paused ? " · paused" : ""}`;
    return;
  }
  bar.value = Math.min(1, Math.max(0, job.progress || 0));
  numbers.textContent = `${job.frames_done} / ${job.frames_total} frames · ${fmt(job.fps)} fps`;
}

export function mountJobs(root) {
  const list = root.querySelector("#job-list");
  const rows = new Map();  // job_id -> {li, parts}: the DOM of each row

  function makeRow(id) {
    const button = (text, onclick, cls = "small") => el("button", { type: "button", class: cls, text, onclick });
    const parts = {
      title: el("strong", { class: "job-title" }),
      status: el("span", { class: "status" }),
      label: el("span", { class: "job-label" }),
      meta: el("span", { class: "job-meta" }),
      progress: el("progress", { id: `job-progress-${id}`, max: "1", value: "0", "aria-label": `Progress of job ${shortId(id)}` }),
      numbers: el("output", { for: `job-progress-${id}`, class: "job-numbers" }),
      error: el("p", { class: "message error job-error", role: "alert" }),
      open: button("Results", () => review.openJob(id)),
      pause: button("Pause", () => jobAction(id, "pause")),
      resume: button("Resume", () => jobAction(id, "resume")),
      step: button("Step", () => jobAction(id, "step")),
      cancel: button("Cancel", () => jobAction(id, "cancel"), "small danger"),
    };
    const li = el("li", { class: "job", "data-job-id": id },
      el("div", { class: "job-head" }, parts.title, parts.status),
      parts.label,
      parts.meta,
      el("div", { class: "progress-row" }, parts.progress, parts.numbers),
      parts.error,
      el("div", { class: "job-actions" }, parts.open, parts.pause, parts.resume, parts.step, parts.cancel));
    return { li, parts };
  }

  function fill({ li, parts }, job, s) {
    const status = job.paused && job.status === "running" ? "paused" : job.status;
    li.dataset.status = job.status;
    li.classList.toggle("selected", s.review.jobId === job.job_id);
    parts.title.textContent = jobTitle(job);
    parts.status.textContent = status;
    parts.status.className = `status status-${status}`;
    const label = jobLabel(s, job);
    parts.label.textContent = label;
    parts.label.hidden = !label;
    li.dataset.kind = (s.jobNotes[job.job_id] || {}).kind || "";
    const mode = job.init ? `one box [${job.init.map((v) => Math.round(v)).join(", ")}]` : "all movers";
    parts.meta.textContent = `job ${shortId(job.job_id)} · ${job.preset} preset · ${mode} · started ${formatTime(job.created_at)}` +
      (job.pace_fps > 0 ? ` · paced at ${fmt(job.pace_fps)} fps` : "") +
      (job.loop ? ` · looping (pass ${job.passes + 1})` : "");
    showProgress(parts.progress, parts.numbers, job);
    const error = s.jobErrors[job.job_id] || job.error || "";
    parts.error.textContent = error;
    parts.error.hidden = !error;
    const active = ACTIVE.has(job.status);
    parts.cancel.hidden = !active;
    parts.pause.hidden = !(job.status === "running" && !job.paused);
    parts.resume.hidden = !(job.status === "running" && job.paused);
    parts.step.hidden = job.status !== "running";
    parts.open.textContent = active ? "Watch" : "Results";
    parts.open.setAttribute("aria-label", `${active ? "Watch" : "Results of"} job ${shortId(job.job_id)} on ${jobTitle(job)}`);
  }

  subscribe((s, p) => {
    if (!changed(s, p, (x) => x, "jobs", "jobErrors", "jobNotes") && !changed(s, p, (x) => x.review, "jobId")) return;
    const jobs = [...s.jobs.values()].sort((a, b) => (a.created_at < b.created_at ? 1 : -1));
    root.querySelector("#jobs-empty").hidden = jobs.length > 0;
    const seen = new Set();
    jobs.forEach((job, index) => {
      seen.add(job.job_id);
      let row = rows.get(job.job_id);
      if (!row) {
        row = makeRow(job.job_id);
        rows.set(job.job_id, row);
      }
      fill(row, job, s);
      if (list.children[index] !== row.li) list.insertBefore(row.li, list.children[index] || null);
    });
    for (const [id, row] of rows) {
      if (!seen.has(id)) { row.li.remove(); rows.delete(id); }
    }
  });
}
