// The parameters of the open job (root: #changes): every change while it ran, with the frame
// it applied from, a change just sent listed at once (until the results confirm its frame),
// and the retune form of a running job showing the value in force.

import * as review from "../review.js";
import { changed, subscribe } from "../store.js";
import { ACTIVE, el, showMessage } from "../util.js";

export function mountChanges(root) {
  const q = (id) => root.querySelector(`#${id}`);
  const form = q("retune-form");
  const input = q("retune-value");
  q("retune-name").addEventListener("change", (event) => { input.value = ""; review.chooseRetuneParam(event.target.value); });
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    review.sendRetune(input.value);
  });

  subscribe((s, p) => {
    const r = s.review;
    if (!r.jobId) return;
    const job = s.jobs.get(r.jobId);
    const active = Boolean(job && ACTIVE.has(job.status));
    if (!p || changed(s, p, (x) => x.review, "doc", "jobId") || changed(s, p, (x) => x, "catalog", "retune") ||
        job !== p.jobs.get(r.jobId)) {
      renderChanges(q, s, job, active);
    }
    const show = active && Boolean(s.catalog);
    form.hidden = !show;
    if (!show) return;
    const select = q("retune-name");
    if (!select.options.length) {
      select.replaceChildren(...s.catalog.params.map((info) => el("option", { value: info.name, text: info.name })));
    }
    if (select.value !== s.retune.name) select.value = s.retune.name;
    const info = s.catalog.params.find((x) => x.name === s.retune.name);
    if (info) {
      const now = review.valueInForce(s, info.name);
      const pending = s.retune.pending.some((x) => x.jobId === job.job_id && x.name === info.name);
      q("retune-range").textContent = `${info.description}. Allowed: ${info.range}.` +
        (now !== undefined ? ` Now: ${now}${pending ? " (from the next frame on)" : ""}.` : "");
      input.placeholder = now !== undefined ? String(now) : "";
    }
    if (changed(s, p, (x) => x.retune, "message")) {
      showMessage(q("retune-message"), s.retune.message);
      if (s.retune.message && s.retune.message.invalid) input.setAttribute("aria-invalid", "true");
      else input.removeAttribute("aria-invalid");
    }
  });
}

function renderChanges(q, s, job, active) {
  const doc = s.review.docFor === s.review.jobId ? s.review.doc : null;
  const changes = (doc && doc.param_changes) || [];
  const items = [];
  let previous = null;
  for (const change of changes) {
    const at = el("strong", { text: `frame ${change.frame}: ` });
    if (previous === null) {
      const preset = job ? job.preset : "";
      const edited = s.catalog
        ? s.catalog.params.filter((info) => info.presets[preset] !== undefined && info.presets[preset] !== change.params[info.name])
        : [];
      items.push(el("li", {}, at, edited.length
        ? `started from the ${preset} preset with ${edited.map((info) => `${info.name} = ${change.params[info.name]}`).join(", ")}`
        : `started with the ${preset} preset unchanged`));
    } else {
      const diff = Object.keys(change.params).filter((k) => JSON.stringify(change.params[k]) !== JSON.stringify(previous[k]));
      items.push(el("li", {}, at,
        diff.length ? diff.map((k) => `${k} ${previous[k]} → ${change.params[k]}`).join(", ") : "no change", " ",
        el("button", { type: "button", class: "link-button", text: "show", "aria-label": `Go to frame ${change.frame}`,
                       onclick: () => review.seek(change.frame) })));
    }
    previous = { ...(previous || {}), ...change.params };
  }
  for (const pending of s.retune.pending.filter((x) => job && x.jobId === job.job_id)) {
    items.push(el("li", { class: "pending", "data-pending": pending.name },
      el("strong", { text: "next frame: " }),
      `${pending.name} ${pending.from} → ${pending.to} (sent when ${pending.frame} frames were done; ` +
      "the results will say the frame it applied from)"));
  }
  q("param-changes").replaceChildren(...items);
  const none = q("param-changes-none");
  none.hidden = !doc || items.length > 1;
  none.textContent = active ? "No changes yet." : "No changes while it ran.";
}
