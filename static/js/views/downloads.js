// The downloads of the open results (root: #downloads): JSON and the exports, and, once a
// correction is kept, the merged results in every format. Every click goes through
// api.js's saveDownload (through review.js / correct.js), so a token is sent and a refusal
// is shown here. The links keep real addresses (for "copy link").

import * as correct from "../correct.js";
import * as review from "../review.js";
import { changed, subscribe } from "../store.js";
import { ACTIVE, showMessage } from "../util.js";

export function mountDownloads(root) {
  const q = (id) => root.querySelector(`#${id}`);
  const plain = [...root.querySelectorAll(".downloads:not(#corrected-downloads) a[data-format]")];
  for (const link of plain) {
    link.addEventListener("click", (event) => {
      event.preventDefault();
      if (!link.classList.contains("disabled")) review.downloadResults(link.dataset.format);
    });
  }
  for (const link of q("corrected-downloads").querySelectorAll("a[data-format]")) {
    link.addEventListener("click", (event) => {
      event.preventDefault();
      if (link.dataset.format === "json") correct.downloadCorrectedJson();
      else correct.exportCorrected(link.dataset.format);
    });
  }
  subscribe((s, p) => {
    const r = s.review;
    if (!r.jobId) return;
    if (changed(s, p, (x) => x.review, "jobId", "doc") || changed(s, p, (x) => x, "jobs")) {
      const job = s.jobs.get(r.jobId);
      const enabled = Boolean(r.doc);
      for (const link of plain) {
        link.href = review.exportUrl(r.jobId, link.dataset.format);
        link.classList.toggle("disabled", !enabled);
        if (enabled) link.removeAttribute("aria-disabled");
        else link.setAttribute("aria-disabled", "true");
        link.title = job && ACTIVE.has(job.status) && enabled ? "the results so far" : "";
      }
    }
    if (changed(s, p, (x) => x, "correction")) {
      q("corrected-downloads").hidden = !(s.correction && s.correction.doc && s.correction.kept === true);
    }
    if (changed(s, p, (x) => x, "downloadMessage")) showMessage(q("download-message"), s.downloadMessage);
  });
}
