// psotrack web UI: plain JavaScript modules, no build step; it speaks only the REST API
// of SPEC.md. This file wires the modules in static/js/ together.

import { initToken, loadHealth } from "./js/api.js";
import * as jobForm from "./js/jobform.js";
import * as jobs from "./js/jobs.js";
import * as results from "./js/results.js";
import { initUpload } from "./js/upload.js";
import { initVideos, loadVideos } from "./js/videos.js";
import { loadViewer } from "./js/viewer.js";

initUpload((video) => loadVideos(video.video_id));
initVideos({ chosen: jobForm.chooseVideo, changed: jobForm.renderVideoSelect });
jobForm.initJobForm((job) => {
  jobs.addJob(job);
  results.openResults(job.job_id);
});
jobs.initJobs({
  open: (jobId) => results.openResults(jobId),
  updated: results.jobsUpdated,
  selected: results.openJobId,
  // A first visit shows something alive: the newest job (e.g. the start-up demo).
  firstList: (list) => { if (!results.openJobId() && list.length) results.openResults(list[0].job_id, { focus: false }); },
});
results.initResults(() => jobs.render(), jobs.cancelJob);

function refreshAll() {
  loadHealth();
  loadVideos();
  jobForm.loadCatalog().then(results.catalogLoaded);
  loadViewer();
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
