// psotrack web UI: plain JavaScript modules, no build step; it speaks only the REST API of
// SPEC.md. The page's state lives in one store (js/store.js); actions (js/actions.js,
// js/review.js, js/correct.js) are its only writers; each view (js/views/) is given its root
// element, owns the ids inside it, and draws from the state; one poller (js/poller.js)
// follows the jobs. This file mounts the views and starts the actions.

import * as actions from "./js/actions.js";
import * as annotatedVideo from "./js/annotated_video.js";
import { openFromAddress } from "./js/review.js";
import { subscribe } from "./js/store.js";
import { writtenHash } from "./js/urlstate.js";
import { mountAddress } from "./js/views/address.js";
import { mountChanges } from "./js/views/changes.js";
import { mountCorrect } from "./js/views/correct.js";
import { mountDownloads } from "./js/views/downloads.js";
import { mountFrame } from "./js/views/frame.js";
import { mountHeader } from "./js/views/header.js";
import { mountJobForm } from "./js/views/jobform.js";
import { mountJobs } from "./js/views/jobs.js";
import { mountOptions } from "./js/views/options.js";
import { mountResults } from "./js/views/results.js";
import { mountTracks } from "./js/views/tracks.js";
import { mountUpload } from "./js/views/upload.js";
import { mountVideos } from "./js/views/videos.js";
import { mountViewer } from "./js/views/viewer.js";

const root = (id) => document.getElementById(id);

mountHeader(root("site-header"));
mountUpload(root("upload"));
mountVideos(root("video-list"));
mountJobForm(root("new-job"));
mountJobs(root("jobs"));
mountResults(root("results"));
mountFrame(root("player"));
mountCorrect(root("correct"));
mountOptions(root("view-options"));
mountTracks(root("tracks"));
mountChanges(root("changes"));
mountDownloads(root("downloads"));
mountViewer(root("viewer"));
mountAddress();

// The annotated-MP4 panel follows the job the results show.
annotatedVideo.initAnnotatedVideo();
subscribe((s, p) => {
  if (!p || s.review.jobId !== p.review.jobId || s.jobs !== p.jobs) {
    annotatedVideo.showJob(s.jobs.get(s.review.jobId) || null);
  }
});

window.addEventListener("hashchange", () => {
  if (window.location.hash !== writtenHash()) openFromAddress({ focus: true });
});

actions.start();
