// Starting a job (root: #new-job): the video, the preset, "track at the clip's frame rate",
// parameters edited in a form built from GET /api/params (each with its range), and the
// optional initial box (initbox.js). A refusal is shown next to the form and next to the
// parameter it names.

import * as actions from "../actions.js";
import { changed, subscribe, videoById } from "../store.js";
import { el, fmt, showMessage } from "../util.js";
import { mountInitBox } from "./initbox.js";
import { videoOrigin } from "./videos.js";

// The parameters SPEC.md names (shown first); the rest go under "More parameters".
const MAIN_PARAMS = ["particles", "iterations", "shift_px", "scale_pct", "inertia",
                     "cognitive", "social", "fitness_threshold", "seed",
                     "fitness", "search_radius", "scale_step_pct", "motion_penalty", "births"];

export function mountJobForm(root) {
  const q = (id) => root.querySelector(`#${id}`);
  const fields = new Map();  // name -> {info, input, error, field}: the DOM built from the catalogue
  let focused = 0;
  mountInitBox(q("init-box"));
  q("job-video").addEventListener("change", (event) => actions.chooseVideo(event.target.value, { focus: false }));
  q("job-preset").addEventListener("change", (event) => actions.choosePreset(event.target.value));
  q("job-pace").addEventListener("change", (event) => actions.setPace(event.target.checked));
  q("param-reset").addEventListener("click", () => actions.resetParams());
  q("job-form").addEventListener("submit", (event) => { event.preventDefault(); actions.submitJob(); });

  function build(catalog) {
    const presetSelect = q("job-preset");
    const known = new Set(Array.from(presetSelect.options).map((o) => o.value));
    for (const name of catalog.presets) {
      if (!known.has(name)) presetSelect.append(el("option", { value: name, text: name }));
    }
    const main = [];
    const more = [];
    fields.clear();
    for (const info of catalog.params) {
      const id = `param-${info.name}`;
      const described = `${id}-hint ${id}-error`;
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
      const bool = info.type === "bool";
      input.addEventListener(bool || info.choices ? "change" : "input",
        () => actions.editParam(info.name, bool ? input.checked : input.value));
      const error = el("span", { id: `${id}-error`, class: "field-error", role: "alert" });
      const field = el("div", { class: `param-field type-${info.type}`, "data-param": info.name },
        el("label", { for: id }, el("code", { text: info.name }),
           info.unit ? el("span", { class: "unit", text: info.unit }) : null),
        input,
        el("span", { id: `${id}-hint`, class: "hint" }, `${info.description}. Allowed: ${info.range}.`),
        error);
      fields.set(info.name, { info, input, error, field });
      (MAIN_PARAMS.includes(info.name) ? main : more).push(field);
    }
    main.sort((a, b) => MAIN_PARAMS.indexOf(a.dataset.param) - MAIN_PARAMS.indexOf(b.dataset.param));
    q("param-main").replaceChildren(...main);
    q("param-more").replaceChildren(...more);
  }

  subscribe((s, p) => {
    const f = s.form;
    if (changed(s, p, (x) => x, "catalog", "catalogError")) {
      if (s.catalog) build(s.catalog);
      else if (s.catalogError) q("param-main").replaceChildren(el("p", { class: "message error", text: s.catalogError }));
    }
    if (changed(s, p, (x) => x, "videos", "form")) {
      const select = q("job-video");
      if (changed(s, p, (x) => x, "videos") && s.videos) {
        select.replaceChildren(...s.videos.map((v) => el("option", {
          value: v.video_id,
          text: `${v.name} · ${v.sample ? "sample" : videoOrigin(v)} · ${v.frames} frames · ${v.width}×${v.height}, ${fmt(v.fps)} fps`,
        })));
      }
      if (select.value !== f.videoId) select.value = f.videoId;
      q("job-preset").value = f.preset;
      q("job-pace").checked = f.pace;
      const video = videoById(s, f.videoId);
      q("job-pace-hint").textContent = `Holds the job to the clip's own rate${video ? ` (${fmt(video.fps)} fps)` : ""} ` +
        "(the API's pace_fps), so that it can be watched and retuned while it runs; unticked, it runs as fast as it can.";
    }
    if (changed(s, p, (x) => x, "form", "catalog")) {
      const edited = actions.editedParams(s);
      for (const [name, { info, input, error, field }] of fields) {
        const value = f.values[name];
        if (value !== undefined) {
          if (info.type === "bool") input.checked = Boolean(value);
          else if (input.value !== String(value)) input.value = String(value);
        }
        field.classList.toggle("edited", name in edited);
        const invalid = f.errorField === name;
        error.textContent = invalid ? f.error : "";
        if (invalid) input.setAttribute("aria-invalid", "true");
        else input.removeAttribute("aria-invalid");
      }
      const n = Object.keys(edited).length;
      q("param-edited").hidden = n === 0;
      q("param-edited").textContent = `${n} changed`;
      if (f.errorField && fields.has(f.errorField) && changed(s, p, (x) => x.form, "errorField")) {
        q("param-details").open = true;
        if (!MAIN_PARAMS.includes(f.errorField)) fields.get(f.errorField).field.closest("details.param-more").open = true;
      }
      showMessage(q("job-error"), f.error ? { text: f.error, kind: "error" } : null);
      q("job-start").disabled = f.busy;
    }
    if ((f.focus || 0) !== focused) {
      focused = f.focus || 0;
      root.scrollIntoView({ behavior: "smooth", block: "start" });
      q("job-video").focus({ preventScroll: true });
    }
  });
}
