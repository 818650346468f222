// psotrack web UI: plain JavaScript modules, no build step; it speaks only the REST API
// of SPEC.md. This file wires the modules in static/js/ together.

import * as annotatedVideo from "./js/annotated_video.js";
import { initToken, loadHealth } from "./js/api.js";
import * as jobForm from "./js/jobform.js";
import * as jobs from "./js/jobs.js";
import * as results from "./js/results.js";
import { state } from "./js/state.js";
import { initUpload } from "./js/upload.js";
import { parseHash, writtenHash } from "./js/urlstate.js";
import { initVideos, loadVideos } from "./js/videos.js";
import { loadViewer } from "./js/viewer.js";

/** Tell the annotated-video panel which job the results show (after an open or a poll). */
const showAnnotated = () => annotatedVideo.showJob(state.jobs.get(results.openJobId()) || null);

/** Open the job, frame and track the address names (a shared view), if the server has that job. */
function openFromHash({ focus }) {
  const wanted = parseHash(window.location.hash);
  if (!wanted.job || !state.jobs.has(wanted.job)) return false;
  results.openResults(wanted.job, { focus, frame: wanted.frame, track: wanted.track });
  showAnnotated();
  return true;
}

initUpload((video) => loadVideos(video.video_id));
initVideos({ chosen: jobForm.chooseVideo, changed: jobForm.renderVideoSelect });
jobForm.initJobForm((job) => {
  jobs.addJob(job);
  results.openResults(job.job_id);
  showAnnotated();
});
jobs.initJobs({
  open: (jobId) => { results.openResults(jobId); showAnnotated(); },
  updated: () => { results.jobsUpdated(); showAnnotated(); },
  selected: results.openJobId,
  // The job the address names; else, on a first visit, something alive: the newest job
  // (e.g. the start-up demo).
  firstList: (list) => {
    if (openFromHash({ focus: true })) return;
    if (!results.openJobId() && list.length) results.openResults(list[0].job_id, { focus: false });
    showAnnotated();
  },
});
results.initResults(() => jobs.render(), jobs.cancelJob, (job) => jobs.addJob(job));
annotatedVideo.initAnnotatedVideo();
window.addEventListener("hashchange", () => {
  if (window.location.hash !== writtenHash()) openFromHash({ focus: true });
});

function refreshAll() {
  loadHealth();
  loadVideos();
  jobForm.loadCatalog().then(results.catalogLoaded);
  loadViewer().then(results.viewerAvailable);
  jobs.schedulePoll(0);
}

let resizeTimer = null;
window.addEventListener("resize", () => {
  clearTimeout(resizeTimer);
  resizeTimer = setTimeout(() => {
    jobForm.redraw();
    results.drawFrame();
    results.drawPlots();
  }, 100);
});

initToken(refreshAll);
refreshAll();
