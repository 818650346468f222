// The page's address as a view of the state: the open job, frame and track
// (`#job=…&frame=…&track=…`, urlstate.js), rewritten as they change (at most every few
// hundred milliseconds while playing).

import { changed, subscribe } from "../store.js";
import { writeHash } from "../urlstate.js";

export function mountAddress() {
  subscribe((s, p) => {
    const r = s.review;
    if (!r.jobId || !changed(s, p, (x) => x.review, "jobId", "frame", "selected", "playing")) return;
    const now = changed(s, p, (x) => x.review, "jobId", "selected", "playing") && !r.playing;
    writeHash({ job: r.jobId, frame: r.frame, track: r.selected }, { now });
  });
}
