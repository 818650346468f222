// 2. Starting a job: the video, the preset, parameters edited in a form built from
// GET /api/params (each with its range), and the optional initial box. A 422 from the
// server is shown next to the form and next to the parameter it names.

import { api } from "./api.js";
import * as initBox from "./initbox.js";
import { state, videoById } from "./state.js";
import { $, el } from "./util.js";

// The parameters SPEC.md names (shown first); the rest go under "More parameters".
const MAIN_PARAMS = ["particles", "iterations", "shift_px", "scale_pct", "inertia",
                     "cognitive", "social", "fitness_threshold", "seed",
                     "fitness", "search_radius", "scale_step_pct", "motion_penalty", "births"];

const fields = new Map();  // name -> {info, input, error, field}
let onCreated = () => {};

/** created(job): the 201 body of POST /api/jobs. */
export function initJobForm(created) {
  onCreated = created;
  initBox.initInitBox();
  $("job-video").addEventListener("change", () => initBox.showVideo($("job-video").value));
  $("job-preset").addEventListener("change", fillPreset);
  $("param-reset").addEventListener("click", fillPreset);
  $("job-form").addEventListener("submit", submit);
}

/** Refill the video choice after the list changed, keeping (or moving to) `selectId`. */
export function renderVideoSelect(selectId) {
  const select = $("job-video");
  const previous = selectId || select.value;
  select.replaceChildren(...state.videos.map((v) => el("option", {
    value: v.video_id,
    text: `${v.name}${v.sample ? " (sample)" : ""} · ${v.frames} frames · ${v.width}×${v.height}`,
  })));
  if (previous && videoById(previous)) select.value = previous;
  initBox.showVideo(select.value);
}

export function chooseVideo(videoId) {
  renderVideoSelect(videoId);
  $("new-job").scrollIntoView({ behavior: "smooth", block: "start" });
  $("job-video").focus({ preventScroll: true });
}

export function redraw() { initBox.draw(); }

// The parameter form -------------------------------------------------------------------

export async function loadCatalog() {
  try {
    state.catalog = await api("/api/params");
  } catch (error) {
    $("param-main").replaceChildren(el("p", { class: "message error", text: `Parameters unavailable: ${error.detail}` }));
    return;
  }
  const presetSelect = $("job-preset");
  const known = new Set(Array.from(presetSelect.options).map((o) => o.value));
  for (const name of state.catalog.presets) {
    if (!known.has(name)) presetSelect.append(el("option", { value: name, text: name }));
  }
  buildForm();
}

function buildForm() {
  const main = [];
  const more = [];
  fields.clear();
  for (const info of state.catalog.params) {
    const id = `param-${info.name}`;
    const hintId = `${id}-hint`;
    const errorId = `${id}-error`;
    const described = `${hintId} ${errorId}`;
    let input;
    if (info.type === "bool") {
      input = el("input", { id, type: "checkbox", name: info.name, "aria-describedby": described });
    } else if (info.choices) {
      input = el("select", { id, name: info.name, "aria-describedby": described },
        ...info.choices.map((c) => el("option", { value: c, text: c })));
    } else {
      input = el("input", {
        id, name: info.name, type: "number", inputmode: info.type === "int" ? "numeric" : "decimal",
        step: info.type === "int" ? "1" : "any",
        min: info.minimum ?? undefined, max: info.maximum ?? undefined, "aria-describedby": described,
      });
    }
    input.addEventListener(info.type === "bool" || info.choices ? "change" : "input", () => {
      clearFieldError(info.name);
      markEdited();
    });
    const error = el("span", { id: errorId, class: "field-error", role: "alert" });
    const field = el("div", { class: `param-field type-${info.type}`, "data-param": info.name },
      el("label", { for: id }, el("code", { text: info.name }),
         info.unit ? el("span", { class: "unit", text: info.unit }) : null),
      input,
      el("span", { id: hintId, class: "hint" }, `${info.description}. Allowed: ${info.range}.`),
      error);
    fields.set(info.name, { info, input, error, field });
    (MAIN_PARAMS.includes(info.name) ? main : more).push(field);
  }
  main.sort((a, b) => MAIN_PARAMS.indexOf(a.dataset.param) - MAIN_PARAMS.indexOf(b.dataset.param));
  $("param-main").replaceChildren(...main);
  $("param-more").replaceChildren(...more);
  fillPreset();
}

function presetValue(info) {
  const preset = $("job-preset").value;
  return info.presets[preset] !== undefined ? info.presets[preset] : info.presets.default;
}

function fillPreset() {
  for (const { info, input } of fields.values()) {
    const value = presetValue(info);
    if (info.type === "bool") input.checked = Boolean(value);
    else input.value = String(value);
    clearFieldError(info.name);
  }
  markEdited();
}

function fieldValue(info, input) {
  if (info.type === "bool") return input.checked;
  if (info.choices || info.type === "str") return input.value;
  const text = input.value.trim();
  const number = Number(text);
  // Anything that is not a number goes to the server as typed: its 422 names the range.
  return text !== "" && Number.isFinite(number) ? number : text;
}

/** The fields whose value differs from the chosen preset (only these are sent). */
function editedParams() {
  const changes = {};
  for (const { info, input, field } of fields.values()) {
    const value = fieldValue(info, input);
    const base = presetValue(info);
    const same = typeof value === "number" && typeof base === "number" ? Math.abs(value - base) < 1e-12 : value === base;
    field.classList.toggle("edited", !same);
    if (!same) changes[info.name] = value;
  }
  return changes;
}

function markEdited() {
  const n = Object.keys(editedParams()).length;
  const badge = $("param-edited");
  badge.hidden = n === 0;
  badge.textContent = `${n} changed`;
}

function clearFieldError(name) {
  const entry = fields.get(name);
  if (!entry) return;
  entry.error.textContent = "";
  entry.input.removeAttribute("aria-invalid");
}

function showError(detail) {
  $("job-error").textContent = detail;
  const named = Array.from(fields.keys())
    .filter((name) => new RegExp(`(^|[^\\w])${name}([^\\w]|$)`).test(detail))
    .sort((a, b) => b.length - a.length);
  if (named.length) {
    const entry = fields.get(named[0]);
    entry.error.textContent = detail;
    entry.input.setAttribute("aria-invalid", "true");
    $("param-details").open = true;
    if (!MAIN_PARAMS.includes(named[0])) entry.field.closest("details.param-more").open = true;
  } else if (/\binit\b|window|box/i.test(detail)) {
    initBox.markInvalid(true);
  }
}

async function submit(event) {
  event.preventDefault();
  $("job-error").textContent = "";
  fields.forEach((_, name) => clearFieldError(name));
  initBox.markInvalid(false);
  const videoId = $("job-video").value;
  const video = videoById(videoId);
  if (!video) { showError("Choose a video first (upload one or pick a sample)."); return; }
  const body = video.sample ? { sample: video.name } : { video_id: videoId };
  body.preset = $("job-preset").value;
  const params = editedParams();
  if (Object.keys(params).length) body.params = params;
  const box = initBox.readBox();
  if (box) {
    if (box.some((v) => !Number.isFinite(v))) {
      showError("The initial box needs all four numbers x, y, w, h (or clear it for multi-target mode).");
      initBox.markInvalid(true);
      return;
    }
    body.init = box;
  }
  const button = $("job-start");
  button.disabled = true;
  try {
    onCreated(await api("/api/jobs", { method: "POST", body }));
  } catch (error) {
    showError(error.detail);
  } finally {
    button.disabled = false;
  }
}
