// The head of the results panel (root: #results): which job is open and what it is (the
// summary counts what is shown, so a kept correction's track is counted), a running job's
// progress and its Cancel button, and the panel's note.

import { jobAction } from "../actions.js";
import { changed, jobTitle, reviewVideo, subscribe } from "../store.js";
import { ACTIVE, fmt, plural, shortId, showMessage } from "../util.js";
import { jobLabel, showProgress } from "./jobs.js";

export function mountResults(root) {
  const q = (id) => root.querySelector(`#${id}`);
  let focused = 0;
  q("results-cancel").addEventListener("click", () => { if (lastJob) jobAction(lastJob, "cancel"); });
  let lastJob = null;
  subscribe((s, p) => {
    const r = s.review;
    lastJob = r.jobId;
    q("results-empty").hidden = Boolean(r.jobId);
    q("results-body").hidden = !r.jobId;
    if (!r.jobId) return;
    const job = s.jobs.get(r.jobId);
    if (!job) return;
    if (changed(s, p, (x) => x.review, "note")) showMessage(q("results-note"), r.note);
    if (!p || job !== p.jobs.get(r.jobId) || changed(s, p, (x) => x.review, "shown", "jobId") ||
        changed(s, p, (x) => x, "videos", "videoMeta", "jobNotes")) {
      const v = reviewVideo(s);
      const bits = [`${jobTitle(job)} (${v.width}×${v.height}, ${v.fps ? `${fmt(v.fps)} fps` : "rate unknown yet"})`,
                    `job ${shortId(job.job_id)}`];
      const label = jobLabel(s, job);
      if (label) bits.push(label);
      bits.push(`${job.preset} preset`, job.status);
      const shown = r.shown;
      if (shown) {
        bits.push(plural(shown.frames.length, "frame"), plural(shown.tracks.length, "track"));
        if (shown.timing && !shown.in_progress && shown.timing.frames_per_second > 0) {
          bits.push(`${fmt(shown.timing.frames_per_second)} fps (${fmt(shown.timing.ms_per_frame)} ms per frame)`);
        }
      }
      q("results-summary").textContent = bits.join(" · ");
      const active = ACTIVE.has(job.status);
      q("results-progress").hidden = !active;
      if (active) {
        showProgress(q("results-progress-bar"), q("results-progress-text"), job);
      }
    }
    if ((r.focus || 0) !== focused) {
      focused = r.focus || 0;
      root.focus({ preventScroll: true });
      root.scrollIntoView({ behavior: "smooth", block: "start" });
    }
  });
}
