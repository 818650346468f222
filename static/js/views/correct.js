// Correcting a track, beside the frame (root: #correct): the track to correct, "draw its box
// on this frame", what is happening, and, once the new run is back, Keep / Keep the original.

import * as correct from "../correct.js";
import { changed, subscribe } from "../store.js";
import { ACTIVE, el, shortId, showMessage } from "../util.js";

export function mountCorrect(root) {
  const q = (id) => root.querySelector(`#${id}`);
  const select = q("correct-track");
  select.addEventListener("change", () => correct.chooseTarget(select.value));
  q("correct-draw").addEventListener("click", () => correct.startDrawing());
  q("correct-cancel").addEventListener("click", () => correct.stopDrawing());
  q("correct-keep").addEventListener("click", () => correct.choose(true));
  q("correct-discard").addEventListener("click", () => correct.choose(false));
  q("correct-undo").addEventListener("click", () => correct.undoChoice());

  subscribe((s, p) => {
    const r = s.review;
    if (!r.jobId) return;
    const job = s.jobs.get(r.jobId);
    if (changed(s, p, (x) => x.review, "doc")) {
      const ids = r.doc ? r.doc.tracks.map((t) => t.id) : [];
      const next = ids.length ? Math.max(...ids) + 1 : 1;
      select.replaceChildren(...ids.map((id) => el("option", { value: String(id), text: `track ${id}` })),
        el("option", { value: `new:${next}`, text: `a new track (id ${next})` }));
    }
    const target = correct.currentTarget(s);
    if (select.value !== target) select.value = target;
    const usable = Boolean(r.doc) && job && !ACTIVE.has(job.status);
    q("correct-draw").disabled = !usable || Boolean(s.drawing);
    q("correct-cancel").hidden = !s.drawing;
    const hint = r.doc && !usable ? { text: "Corrections can be made once the job has ended.", kind: "" } : null;
    showMessage(q("correct-message"), s.correctMessage || hint);
    if (changed(s, p, (x) => x, "correction")) renderCompare(q, s.correction);
  });
}

function renderCompare(q, c) {
  const comparing = Boolean(c && c.doc);
  q("correct-compare").hidden = !comparing;
  if (!comparing) return;
  const who = c.new_track ? `new track ${c.track_id}` : `track ${c.track_id}`;
  if (c.kept === null) {
    q("correct-legend").textContent = `Re-tracked ${who} from frame ${c.from_frame} (job ${shortId(c.job_id)}): ` +
      "the new boxes are drawn white with “new”, the old ones in the track's colour. Keep one:";
  } else {
    q("correct-legend").textContent = c.kept
      ? `Kept: ${who} from frame ${c.from_frame} comes from job ${shortId(c.job_id)}; the results shown and the corrected downloads are merged.`
      : `Kept the original ${who} (the re-run from frame ${c.from_frame}, job ${shortId(c.job_id)}, is set aside).`;
  }
  q("correct-keep").hidden = q("correct-discard").hidden = c.kept !== null;
  q("correct-undo").hidden = c.kept === null;
}
