// Retuning a running job from the results panel: PATCH /api/jobs/{id}/params, applied by
// the tracker from its next frame on (the same effect as the viewer's sliders).

import { api } from "./api.js";
import { state } from "./state.js";
import { $, ACTIVE, el } from "./util.js";

let currentJob = () => null;

const infoOf = (name) => state.catalog && state.catalog.params.find((p) => p.name === name);

/** Show the form while `job` is queued or running (and the catalogue is known). */
export function updateRetune() {
  const job = currentJob();
  const show = Boolean(job && ACTIVE.has(job.status) && state.catalog);
  $("retune-form").hidden = !show;
  if (!show) return;
  const select = $("retune-name");
  if (!select.options.length) {
    select.replaceChildren(...state.catalog.params.map((p) => el("option", { value: p.name, text: p.name })));
    select.value = "particles";
  }
  showRange();
}

function showRange() {
  const info = infoOf($("retune-name").value);
  if (!info) return;
  const job = currentJob();
  const now = job && job.params ? job.params[info.name] : undefined;
  $("retune-range").textContent = `${info.description}. Allowed: ${info.range}.` + (now !== undefined ? ` Now: ${now}.` : "");
  $("retune-value").placeholder = now !== undefined ? String(now) : "";
}

function parseValue(info, text) {
  if (info.type === "bool") {
    if (/^(true|1|yes|on)$/i.test(text)) return true;
    if (/^(false|0|no|off)$/i.test(text)) return false;
    return text;
  }
  if (info.type !== "str" && text !== "" && Number.isFinite(Number(text))) return Number(text);
  return text;  // the server's 422 says what is allowed
}

/** job(): the job the results panel shows. */
export function initRetune(job) {
  currentJob = job;
  $("retune-name").addEventListener("change", () => { $("retune-value").value = ""; showRange(); });
  $("retune-form").addEventListener("submit", async (event) => {
    event.preventDefault();
    const info = infoOf($("retune-name").value);
    const target = currentJob();
    if (!info || !target) return;
    const message = $("retune-message");
    const input = $("retune-value");
    try {
      const answer = await api(`/api/jobs/${target.job_id}/params`, {
        method: "PATCH", body: { [info.name]: parseValue(info, input.value.trim()) },
      });
      message.className = "message ok";
      message.textContent = `${info.name} = ${answer.params[info.name]} from the next frame on.`;
      input.removeAttribute("aria-invalid");
    } catch (error) {
      message.className = "message error";
      message.textContent = error.detail;
      input.setAttribute("aria-invalid", "true");
    }
  });
}
