// What the frame shows (root: #view-options): lost tracks, ids, and a fitness filter whose
// range follows the open results' fitness scale.

import * as review from "../review.js";
import { changed, subscribe } from "../store.js";
import { fmt } from "../util.js";
import { derive } from "./tracks.js";

export function mountOptions(root) {
  const q = (id) => root.querySelector(`#${id}`);
  const filter = q("fitness-filter");
  q("show-lost").addEventListener("change", (event) => review.setShowLost(event.target.checked));
  q("show-ids").addEventListener("change", (event) => review.setShowIds(event.target.checked));
  filter.addEventListener("input", () => review.setMinFitness(filter.value));
  subscribe((s, p) => {
    const r = s.review;
    if (!changed(s, p, (x) => x.review, "shown", "minFitness", "showLost", "showIds")) return;
    q("show-lost").checked = r.showLost;
    q("show-ids").checked = r.showIds;
    const top = Math.max(1, derive(r.shown).top || 0) * 1.15;
    filter.max = top.toFixed(2);
    if (Number(filter.value) !== r.minFitness) filter.value = String(r.minFitness);
    q("fitness-filter-value").textContent = r.minFitness > 0 ? `≥ ${fmt(r.minFitness, 2)}` : "off";
  });
}
