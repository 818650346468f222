/* psotrack web UI: plain JavaScript, no build step, speaks only the REST API (SPEC.md). */
"use strict";

(() => {
  // ---------------------------------------------------------------------------------
  // Small helpers

  const $ = (id) => document.getElementById(id);
  const POLL_ACTIVE_MS = 500;   // while a job is queued or running
  const POLL_IDLE_MS = 4000;    // otherwise (jobs may be started by the viewer or the CLI)
  const ACTIVE = new Set(["queued", "running"]);
  // Track colours: saturated hues that the sample scenes' movers and backgrounds avoid.
  const PALETTE = ["#39ff14", "#ffe600", "#ff3df5", "#00d0ff", "#ff8c00", "#ffffff",
                   "#a98bff", "#ff5e5e", "#7dffd4", "#c8ff00"];
  // The parameters SPEC.md names (shown first); the rest go under "More parameters".
  const MAIN_PARAMS = ["particles", "iterations", "shift_px", "scale_pct", "inertia",
                       "cognitive", "social", "fitness_threshold", "seed"];

  const trackColour = (id) => PALETTE[(Math.max(1, id) - 1) % PALETTE.length];

  function el(tag, attrs = {}, ...children) {
    const node = document.createElement(tag);
    for (const [key, value] of Object.entries(attrs)) {
      if (value === undefined || value === null || value === false) continue;
      if (key === "class") node.className = value;
      else if (key === "text") node.textContent = value;
      else if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
      else node.setAttribute(key, value === true ? "" : value);
    }
    for (const child of children) {
      if (child !== null && child !== undefined) node.append(child);
    }
    return node;
  }

  function formatBytes(n) {
    if (!Number.isFinite(n)) return "";
    const units = ["B", "KB", "MB", "GB"];
    let i = 0;
    while (n >= 1024 && i < units.length - 1) { n /= 1024; i += 1; }
    return `${n.toFixed(i === 0 ? 0 : 1)} ${units[i]}`;
  }

  const fmt = (x, digits = 1) => (Number.isFinite(x) ? x.toFixed(digits) : "–");
  const shortId = (id) => String(id).slice(0, 8);

  function formatTime(iso) {
    if (!iso) return "";
    const d = new Date(iso);
    return Number.isNaN(d.getTime()) ? iso : d.toLocaleTimeString();
  }

  // ---------------------------------------------------------------------------------
  // API access (with an optional bearer token, asked for on the first 401)

  let token = sessionStorage.getItem("psotrack-token") || "";

  function authHeaders(extra = {}) {
    return token ? { ...extra, Authorization: `Bearer ${token}` } : extra;
  }

  class ApiError extends Error {
    constructor(status, detail) {
      super(detail);
      this.status = status;
      this.detail = detail;
    }
  }

  async function errorDetail(response) {
    try {
      const body = await response.json();
      if (body && typeof body.detail === "string") return body.detail;
      if (body && body.detail) return JSON.stringify(body.detail);
    } catch (_) { /* not JSON */ }
    return `${response.status} ${response.statusText || "error"}`;
  }

  async function api(path, { method = "GET", body, raw = false } = {}) {
    const options = { method, headers: authHeaders() };
    if (body !== undefined) {
      options.headers["Content-Type"] = "application/json";
      options.body = JSON.stringify(body);
    }
    let response;
    try {
      response = await fetch(path, options);
    } catch (error) {
      setServerStatus(false, "cannot reach the server");
      throw new ApiError(0, "cannot reach the server; is `psotrack serve` still running?");
    }
    if (response.status === 401) showTokenBar();
    if (!response.ok) throw new ApiError(response.status, await errorDetail(response));
    setServerStatus(true);
    if (raw) return response;
    return response.status === 204 ? null : response.json();
  }

  function showTokenBar() {
    $("token-bar").hidden = false;
    $("token-input").focus();
  }

  $("token-form").addEventListener("submit", (event) => {
    event.preventDefault();
    token = $("token-input").value.trim();
    sessionStorage.setItem("psotrack-token", token);
    $("token-bar").hidden = true;
    refreshAll();
  });

  let serverVersion = "";
  function setServerStatus(ok, text) {
    const node = $("server-status");
    node.classList.toggle("bad", !ok);
    node.textContent = ok ? `server ok${serverVersion ? ` · v${serverVersion}` : ""}` : text;
  }

  // ---------------------------------------------------------------------------------
  // State

  const state = {
    videos: [],          // GET /api/videos
    catalog: null,       // GET /api/params
    jobs: new Map(),     // job_id -> job
    jobRows: new Map(),  // job_id -> {li, parts}
    pollTimer: null,
  };

  // ---------------------------------------------------------------------------------
  // 1. Upload (XMLHttpRequest for real upload progress events)

  const fileInput = $("file-input");
  const dropZone = $("drop-zone");
  let uploading = false;

  fileInput.addEventListener("change", () => {
    if (fileInput.files && fileInput.files[0]) uploadFile(fileInput.files[0]);
  });

  // Dropping anywhere on the page uploads; the drop zone lights up while dragging.
  let dragDepth = 0;
  const hasFiles = (event) => event.dataTransfer && Array.from(event.dataTransfer.types || []).includes("Files");
  document.addEventListener("dragenter", (event) => {
    if (!hasFiles(event)) return;
    dragDepth += 1;
    dropZone.classList.add("dragging");
    document.body.classList.add("dragging");
  });
  document.addEventListener("dragleave", () => {
    dragDepth = Math.max(0, dragDepth - 1);
    if (dragDepth === 0) {
      dropZone.classList.remove("dragging");
      document.body.classList.remove("dragging");
    }
  });
  document.addEventListener("dragover", (event) => {
    if (!hasFiles(event)) return;
    event.preventDefault();
    event.dataTransfer.dropEffect = "copy";
  });
  document.addEventListener("drop", (event) => {
    if (!hasFiles(event)) return;
    event.preventDefault();
    dragDepth = 0;
    dropZone.classList.remove("dragging");
    document.body.classList.remove("dragging");
    const file = event.dataTransfer.files && event.dataTransfer.files[0];
    if (file) uploadFile(file);
  });

  function setUploadMessage(text, kind = "") {
    const node = $("upload-message");
    node.textContent = text;
    node.className = `message ${kind}`;
    node.setAttribute("role", kind === "error" ? "alert" : "status");
  }

  function uploadFile(file) {
    if (uploading) {
      setUploadMessage("An upload is already running; wait for it to finish.", "error");
      return;
    }
    uploading = true;
    const box = $("upload-box");
    const bar = $("upload-progress");
    const percent = $("upload-percent");
    box.hidden = false;
    box.classList.remove("failed");
    bar.value = 0;
    percent.textContent = "0%";
    $("upload-label").textContent = `Uploading ${file.name} (${formatBytes(file.size)})`;
    setUploadMessage("");

    const form = new FormData();
    form.append("file", file, file.name);
    const xhr = new XMLHttpRequest();
    xhr.open("POST", "/api/videos");
    for (const [key, value] of Object.entries(authHeaders())) xhr.setRequestHeader(key, value);
    xhr.responseType = "text";
    xhr.upload.addEventListener("progress", (event) => {
      if (!event.lengthComputable) return;
      const p = Math.round((100 * event.loaded) / event.total);
      bar.value = p;
      percent.textContent = `${p}%`;
    });
    xhr.upload.addEventListener("load", () => {
      bar.value = 100;
      percent.textContent = "100%";
      $("upload-label").textContent = `Uploaded ${file.name}; the server is checking the video…`;
    });
    const done = () => {
      uploading = false;
      fileInput.value = "";
    };
    xhr.addEventListener("load", () => {
      done();
      let body = null;
      try { body = JSON.parse(xhr.responseText); } catch (_) { /* not JSON */ }
      if (xhr.status === 201 && body) {
        $("upload-label").textContent = `Uploaded ${file.name}`;
        setUploadMessage(`Added “${body.name}”: ${body.frames} frames, ${body.width}×${body.height}, ` +
                         `${fmt(body.fps)} fps. It is selected below, ready to track.`, "ok");
        loadVideos(body.video_id);
        return;
      }
      if (xhr.status === 401) showTokenBar();
      box.classList.add("failed");
      $("upload-label").textContent = `Upload of ${file.name} refused`;
      const detail = body && body.detail ? (typeof body.detail === "string" ? body.detail : JSON.stringify(body.detail))
                                         : `${xhr.status} ${xhr.statusText}`;
      const why = xhr.status === 413 ? " (too large)" : (xhr.status === 415 || xhr.status === 422) ? " (not a usable video)" : "";
      setUploadMessage(`The server refused ${file.name}${why}: ${detail}`, "error");
    });
    xhr.addEventListener("error", () => {
      done();
      box.classList.add("failed");
      $("upload-label").textContent = `Upload of ${file.name} failed`;
      setUploadMessage("The upload was cut off by the server or the network. " +
                       "If the file is very large, it may exceed the server's upload limit.", "error");
    });
    xhr.addEventListener("abort", () => {
      done();
      setUploadMessage("Upload cancelled.", "error");
    });
    xhr.send(form);
  }

  // ---------------------------------------------------------------------------------
  // Video list

  async function loadVideos(selectId) {
    try {
      state.videos = await api("/api/videos");
    } catch (error) {
      $("video-rows").replaceChildren(el("tr", {}, el("td", { colspan: 6, text: error.detail })));
      return;
    }
    renderVideos();
    renderVideoSelect(selectId);
  }

  function renderVideos() {
    const rows = state.videos.map((v) => el("tr", { "data-video-id": v.video_id },
      el("th", { scope: "row" }, v.name, v.sample ? el("span", { class: "badge", text: "sample" }) : null),
      el("td", { text: String(v.frames) }),
      el("td", { text: `${v.width}×${v.height}` }),
      el("td", { text: fmt(v.fps) }),
      el("td", { text: formatBytes(v.size_bytes) }),
      el("td", {}, el("button", {
        type: "button", class: "small", "aria-label": `Track ${v.name}`, text: "Track…",
        onclick: () => {
          renderVideoSelect(v.video_id);
          $("new-job").scrollIntoView({ behavior: "smooth", block: "start" });
          $("job-video").focus({ preventScroll: true });
        },
      }))));
    $("video-rows").replaceChildren(...(rows.length ? rows : [el("tr", {}, el("td", { colspan: 6, text: "No videos yet: upload one." }))]));
  }

  function renderVideoSelect(selectId) {
    const select = $("job-video");
    const previous = selectId || select.value;
    select.replaceChildren(...state.videos.map((v) => el("option", {
      value: v.video_id,
      text: `${v.name}${v.sample ? " (sample)" : ""} · ${v.frames} frames · ${v.width}×${v.height}`,
    })));
    if (previous && state.videos.some((v) => v.video_id === previous)) select.value = previous;
    if (select.value !== initBox.videoId) loadInitFrame();
  }

  const videoById = (id) => state.videos.find((v) => v.video_id === id);

  // ---------------------------------------------------------------------------------
  // Frames: fetched as JPEG (with the token if any), decoded once, kept in a small cache

  const frameCache = new Map();  // key -> Promise<ImageBitmap|HTMLImageElement>
  const FRAME_CACHE_MAX = 80;

  function loadImage(url) {
    return fetch(url, { headers: authHeaders() }).then(async (response) => {
      if (!response.ok) throw new ApiError(response.status, await errorDetail(response));
      const blob = await response.blob();
      if (window.createImageBitmap) return createImageBitmap(blob);
      return new Promise((resolve, reject) => {
        const img = new Image();
        img.onload = () => resolve(img);
        img.onerror = () => reject(new ApiError(0, "frame did not decode"));
        img.src = URL.createObjectURL(blob);
      });
    });
  }

  function getFrame(videoId, index) {
    const key = `${videoId}#${index}`;
    if (frameCache.has(key)) {
      const hit = frameCache.get(key);
      frameCache.delete(key);
      frameCache.set(key, hit);  // most recent last
      return hit;
    }
    const promise = loadImage(`/api/videos/${encodeURIComponent(videoId)}/frames/${index}`);
    promise.catch(() => frameCache.delete(key));
    frameCache.set(key, promise);
    while (frameCache.size > FRAME_CACHE_MAX) frameCache.delete(frameCache.keys().next().value);
    return promise;
  }

  /** Size a canvas's backing store to its displayed size (times devicePixelRatio). */
  function fitCanvas(canvas, aspectW, aspectH, maxHeightPx) {
    const parent = canvas.parentElement;
    let cssW = parent.clientWidth || 320;
    if (maxHeightPx && cssW * aspectH / aspectW > maxHeightPx) cssW = maxHeightPx * aspectW / aspectH;
    const cssH = cssW * aspectH / aspectW;
    canvas.style.width = `${Math.round(cssW)}px`;
    canvas.style.height = `${Math.round(cssH)}px`;
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(cssW * dpr));
    const h = Math.max(1, Math.round(cssH * dpr));
    if (canvas.width !== w) canvas.width = w;
    if (canvas.height !== h) canvas.height = h;
    return { w, h, scale: w / aspectW };
  }

  // ---------------------------------------------------------------------------------
  // 2. New job: preset, parameter form, initial box drawn on the first frame

  const initBox = { videoId: null, image: null, box: null, dragging: null };
  const initCanvas = $("init-canvas");
  const initInputs = ["init-x", "init-y", "init-w", "init-h"].map($);

  async function loadInitFrame() {
    const videoId = $("job-video").value;
    initBox.videoId = videoId;
    initBox.image = null;
    clearInitBox();
    if (!videoId) { drawInit(); return; }
    const video = videoById(videoId);
    if (video) {
      initInputs[0].max = initInputs[2].max = String(video.width);
      initInputs[1].max = initInputs[3].max = String(video.height);
    }
    drawInit();
    try {
      const image = await getFrame(videoId, 0);
      if (initBox.videoId === videoId) { initBox.image = image; drawInit(); }
    } catch (error) {
      $("init-mode").textContent = `The first frame could not be loaded: ${error.detail}`;
    }
  }

  function initGeometry() {
    const video = videoById(initBox.videoId) || { width: 320, height: 240 };
    return { video, ...fitCanvas(initCanvas, video.width, video.height, 340) };
  }

  function drawInit() {
    const { video, w, h, scale } = initGeometry();
    const ctx = initCanvas.getContext("2d");
    ctx.fillStyle = "#1c1f24";
    ctx.fillRect(0, 0, w, h);
    if (initBox.image) ctx.drawImage(initBox.image, 0, 0, w, h);
    else {
      ctx.fillStyle = "#9aa3ad";
      ctx.font = `${Math.round(14 * (window.devicePixelRatio || 1))}px sans-serif`;
      ctx.fillText(initBox.videoId ? "loading the first frame…" : "choose a video", 12, 24 * (window.devicePixelRatio || 1));
    }
    const b = initBox.box;
    if (b && b[2] > 0 && b[3] > 0) {
      ctx.save();
      ctx.fillStyle = "rgba(0, 0, 0, 0.45)";  // dim everything but the box
      ctx.beginPath();
      ctx.rect(0, 0, w, h);
      ctx.rect(b[0] * scale, b[1] * scale, b[2] * scale, b[3] * scale);
      ctx.fill("evenodd");
      ctx.strokeStyle = PALETTE[0];
      ctx.lineWidth = Math.max(2, Math.round(scale));
      ctx.strokeRect(b[0] * scale, b[1] * scale, b[2] * scale, b[3] * scale);
      ctx.restore();
    }
    void video;
  }

  function setInitBox(box, { fromInputs = false } = {}) {
    initBox.box = box;
    if (!fromInputs) {
      initInputs.forEach((input, i) => { input.value = box ? String(Math.round(box[i])) : ""; });
    }
    updateInitMode();
    drawInit();
  }

  function clearInitBox() { setInitBox(null); }

  function readInitInputs() {
    const values = initInputs.map((input) => input.value.trim());
    if (values.every((v) => v === "")) return null;
    return values.map((v) => (v === "" ? NaN : Number(v)));
  }

  function updateInitMode() {
    const box = readInitInputs();
    const node = $("init-mode");
    if (!box) node.textContent = "Mode: detect and track every moving object.";
    else if (box.some((v) => !Number.isFinite(v))) node.textContent = "Fill in all four of x, y, w, h (or clear them).";
    else node.textContent = `Mode: track one object from the box [${box.map((v) => Math.round(v)).join(", ")}].`;
  }

  initInputs.forEach((input) => input.addEventListener("input", () => {
    const box = readInitInputs();
    setInitBox(box && box.every(Number.isFinite) ? box : null, { fromInputs: true });
  }));
  $("init-clear").addEventListener("click", clearInitBox);
  $("job-video").addEventListener("change", loadInitFrame);

  function canvasPoint(event) {
    const rect = initCanvas.getBoundingClientRect();
    const video = videoById(initBox.videoId);
    if (!video || rect.width === 0) return null;
    const x = ((event.clientX - rect.left) / rect.width) * video.width;
    const y = ((event.clientY - rect.top) / rect.height) * video.height;
    return [Math.min(video.width, Math.max(0, x)), Math.min(video.height, Math.max(0, y))];
  }

  initCanvas.addEventListener("pointerdown", (event) => {
    const p = canvasPoint(event);
    if (!p) return;
    initCanvas.setPointerCapture(event.pointerId);
    initBox.dragging = p;
    event.preventDefault();
  });
  initCanvas.addEventListener("pointermove", (event) => {
    if (!initBox.dragging) return;
    const p = canvasPoint(event);
    if (!p) return;
    const [x0, y0] = initBox.dragging;
    setInitBox([Math.min(x0, p[0]), Math.min(y0, p[1]), Math.abs(p[0] - x0), Math.abs(p[1] - y0)]);
  });
  const endDrag = (event) => {
    if (!initBox.dragging) return;
    initBox.dragging = null;
    if (initCanvas.hasPointerCapture(event.pointerId)) initCanvas.releasePointerCapture(event.pointerId);
    const b = initBox.box;
    if (b && (Math.round(b[2]) < 2 || Math.round(b[3]) < 2)) clearInitBox();  // a click, not a drag
    else if (b) setInitBox(b.map((v) => Math.round(v)));
  };
  initCanvas.addEventListener("pointerup", endDrag);
  initCanvas.addEventListener("pointercancel", endDrag);

  // Parameter form, built from GET /api/params ----------------------------------------

  const paramInputs = new Map();  // name -> {info, input, error}

  async function loadCatalog() {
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
    buildParamForm();
    updateRetune();
  }

  function buildParamForm() {
    const main = [];
    const more = [];
    for (const info of state.catalog.params) {
      const id = `param-${info.name}`;
      const hintId = `${id}-hint`;
      const errorId = `${id}-error`;
      let input;
      if (info.type === "bool") {
        input = el("input", { id, type: "checkbox", name: info.name, "aria-describedby": `${hintId} ${errorId}` });
      } else if (info.choices) {
        input = el("select", { id, name: info.name, "aria-describedby": `${hintId} ${errorId}` },
          ...info.choices.map((c) => el("option", { value: c, text: c })));
      } else {
        input = el("input", {
          id, name: info.name, type: "number", inputmode: info.type === "int" ? "numeric" : "decimal",
          step: info.type === "int" ? "1" : "any",
          min: info.minimum ?? undefined, max: info.maximum ?? undefined,
          "aria-describedby": `${hintId} ${errorId}`,
        });
      }
      input.addEventListener(info.type === "bool" || info.choices ? "change" : "input", () => {
        clearFieldError(info.name);
        markEdited();
      });
      const unit = info.unit ? ` ${info.unit}` : "";
      const error = el("span", { id: errorId, class: "field-error", role: "alert" });
      const field = el("div", { class: `param-field type-${info.type}`, "data-param": info.name },
        el("label", { for: id }, el("code", { text: info.name }), unit ? el("span", { class: "unit", text: unit.trim() }) : null),
        input,
        el("span", { id: hintId, class: "hint" }, `${info.description}. Allowed: ${info.range}.`),
        error);
      paramInputs.set(info.name, { info, input, error, field });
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
    for (const { info, input } of paramInputs.values()) {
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
    for (const { info, input, field } of paramInputs.values()) {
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
    const entry = paramInputs.get(name);
    if (!entry) return;
    entry.error.textContent = "";
    entry.input.removeAttribute("aria-invalid");
  }

  /** Show a 422 message next to the form, and next to the parameter it names. */
  function showJobError(detail) {
    $("job-error").textContent = detail;
    const named = Array.from(paramInputs.keys())
      .filter((name) => new RegExp(`(^|[^\\w])${name}([^\\w]|$)`).test(detail))
      .sort((a, b) => b.length - a.length);
    if (named.length) {
      const entry = paramInputs.get(named[0]);
      entry.error.textContent = detail;
      entry.input.setAttribute("aria-invalid", "true");
      $("param-details").open = true;
      if (!MAIN_PARAMS.includes(named[0])) entry.field.closest("details.param-more").open = true;
    }
    if (/\binit\b|window|box/i.test(detail) && !named.length) initInputs.forEach((i) => i.setAttribute("aria-invalid", "true"));
  }

  $("job-preset").addEventListener("change", fillPreset);
  $("param-reset").addEventListener("click", fillPreset);

  $("job-form").addEventListener("submit", async (event) => {
    event.preventDefault();
    $("job-error").textContent = "";
    paramInputs.forEach((_, name) => clearFieldError(name));
    initInputs.forEach((i) => i.removeAttribute("aria-invalid"));
    const videoId = $("job-video").value;
    const video = videoById(videoId);
    if (!video) { showJobError("Choose a video first (upload one or pick a sample)."); return; }
    const body = video.sample ? { sample: video.name } : { video_id: videoId };
    body.preset = $("job-preset").value;
    const params = editedParams();
    if (Object.keys(params).length) body.params = params;
    const box = readInitInputs();
    if (box) {
      if (box.some((v) => !Number.isFinite(v))) {
        showJobError("The initial box needs all four numbers x, y, w, h (or clear it for multi-target mode).");
        initInputs.forEach((i) => i.setAttribute("aria-invalid", "true"));
        return;
      }
      body.init = box;
    }
    const button = $("job-start");
    button.disabled = true;
    try {
      const job = await api("/api/jobs", { method: "POST", body });
      state.jobs.set(job.job_id, job);
      renderJobs();
      openResults(job.job_id);
      schedulePoll(0);
    } catch (error) {
      showJobError(error.detail);
    } finally {
      button.disabled = false;
    }
  });

  // ---------------------------------------------------------------------------------
  // 3. Jobs: polled every 500 ms while something is active; rows are updated in place so
  //    keyboard focus on their buttons survives the updates.

  async function pollJobs() {
    state.pollTimer = null;
    let list = null;
    try {
      list = await api("/api/jobs");
    } catch (_) { /* status shown in the header */ }
    if (list) {
      state.jobs = new Map(list.map((job) => [job.job_id, job]));
      renderJobs();
      onJobsUpdated();
      if (!state.firstPollDone) {
        state.firstPollDone = true;
        // A first visit shows something alive: the newest job (e.g. the start-up demo).
        if (!results.jobId && list.length) openResults(list[0].job_id, { focus: false });
      }
    }
    const active = list ? list.some((job) => ACTIVE.has(job.status)) : false;
    schedulePoll(active ? POLL_ACTIVE_MS : POLL_IDLE_MS);
  }

  function schedulePoll(ms) {
    if (state.pollTimer !== null) clearTimeout(state.pollTimer);
    state.pollTimer = setTimeout(pollJobs, ms);
  }

  function jobTitle(job) {
    return job.video_name || job.sample || job.video_id;
  }

  function makeJobRow(job) {
    const parts = {};
    parts.title = el("strong", { class: "job-title" });
    parts.status = el("span", { class: "status" });
    parts.meta = el("span", { class: "job-meta" });
    const progressId = `job-progress-${job.job_id}`;
    parts.progress = el("progress", { id: progressId, max: "1", value: "0", "aria-label": `Progress of job ${shortId(job.job_id)}` });
    parts.numbers = el("output", { for: progressId, class: "job-numbers" });
    parts.error = el("p", { class: "message error job-error" });
    parts.open = el("button", { type: "button", class: "small", text: "Results", onclick: () => openResults(job.job_id) });
    parts.pause = el("button", { type: "button", class: "small", text: "Pause", onclick: () => jobAction(job.job_id, "pause") });
    parts.resume = el("button", { type: "button", class: "small", text: "Resume", onclick: () => jobAction(job.job_id, "resume") });
    parts.step = el("button", { type: "button", class: "small", text: "Step", onclick: () => jobAction(job.job_id, "step") });
    parts.cancel = el("button", { type: "button", class: "small danger", text: "Cancel", onclick: () => jobAction(job.job_id, "cancel") });
    const li = el("li", { class: "job", "data-job-id": job.job_id },
      el("div", { class: "job-head" }, parts.title, parts.status),
      parts.meta,
      el("div", { class: "progress-row" }, parts.progress, parts.numbers),
      parts.error,
      el("div", { class: "job-actions" }, parts.open, parts.pause, parts.resume, parts.step, parts.cancel));
    return { li, parts };
  }

  function renderJobs() {
    const list = $("job-list");
    const jobs = Array.from(state.jobs.values()).sort((a, b) => (a.created_at < b.created_at ? 1 : -1));
    $("jobs-empty").hidden = jobs.length > 0;
    const seen = new Set();
    jobs.forEach((job, index) => {
      seen.add(job.job_id);
      let row = state.jobRows.get(job.job_id);
      if (!row) {
        row = makeJobRow(job);
        state.jobRows.set(job.job_id, row);
      }
      updateJobRow(row, job);
      if (list.children[index] !== row.li) list.insertBefore(row.li, list.children[index] || null);
    });
    for (const [id, row] of state.jobRows) {
      if (!seen.has(id)) { row.li.remove(); state.jobRows.delete(id); }
    }
  }

  function updateJobRow({ li, parts }, job) {
    const status = job.paused && job.status === "running" ? "paused" : job.status;
    li.dataset.status = job.status;
    li.classList.toggle("selected", results.jobId === job.job_id);
    parts.title.textContent = jobTitle(job);
    parts.status.textContent = status;
    parts.status.className = `status status-${status}`;
    const mode = job.init ? `one box [${job.init.map((v) => Math.round(v)).join(", ")}]` : "all movers";
    parts.meta.textContent = `job ${shortId(job.job_id)} · ${job.preset} preset · ${mode} · started ${formatTime(job.created_at)}` +
      (job.loop ? ` · looping (pass ${job.passes + 1})` : "");
    parts.progress.value = Math.min(1, Math.max(0, job.progress || 0));
    parts.numbers.textContent = `${job.frames_done} / ${job.frames_total} frames · ${fmt(job.fps)} fps`;
    parts.error.textContent = job.error ? job.error : "";
    parts.error.hidden = !job.error;
    const active = ACTIVE.has(job.status);
    parts.cancel.hidden = !active;
    parts.pause.hidden = !(job.status === "running" && !job.paused);
    parts.resume.hidden = !(job.status === "running" && job.paused);
    parts.step.hidden = job.status !== "running";
    parts.open.textContent = active ? "Watch" : "Results";
    parts.open.setAttribute("aria-label", `${active ? "Watch" : "Results of"} job ${shortId(job.job_id)} on ${jobTitle(job)}`);
  }

  async function jobAction(jobId, action) {
    const row = state.jobRows.get(jobId);
    try {
      const job = action === "cancel" ? await api(`/api/jobs/${jobId}`, { method: "DELETE" })
                                      : await api(`/api/jobs/${jobId}/${action}`, { method: "POST" });
      state.jobs.set(job.job_id, job);
      renderJobs();
      onJobsUpdated();
    } catch (error) {
      if (row) { row.parts.error.hidden = false; row.parts.error.textContent = error.detail; }
    }
    schedulePoll(0);
  }

  // ---------------------------------------------------------------------------------
  // 4. Results: frame + boxes, fitness and path plots, parameter changes, downloads

  const results = {
    jobId: null, job: null, doc: null, video: null, frame: 0, wanted: 0, loading: false,
    image: null, imageIndex: -1, fitness: null, loadedFor: null,
  };
  const slider = $("frame-slider");
  const frameCanvas = $("frame-canvas");

  async function openResults(jobId, { focus = true } = {}) {
    const job = state.jobs.get(jobId);
    if (!job) return;
    const changed = results.jobId !== jobId;
    results.jobId = jobId;
    results.job = job;
    if (changed) {
      results.doc = null;
      results.loadedFor = null;
      results.image = null;
      results.imageIndex = -1;
      results.userMoved = false;
      // A running job opens at its newest tracked frame and follows it.
      results.frame = ACTIVE.has(job.status) ? Math.max(0, job.frames_done - 1) : 0;
    }
    $("results-empty").hidden = true;
    $("results-body").hidden = false;
    renderJobs();
    await loadResultsDoc();
    if (focus) {
      $("results").focus({ preventScroll: true });
      $("results").scrollIntoView({ behavior: "smooth", block: "start" });
    }
  }

  function videoForJob(job) {
    const known = videoById(job.video_id);
    if (known) return known;
    return { video_id: job.video_id, name: jobTitle(job), frames: job.frames_total, width: 640, height: 480, fps: 25 };
  }

  async function loadResultsDoc() {
    const job = results.job;
    if (!job) return;
    results.video = videoForJob(job);
    const jsonUrl = `/api/jobs/${job.job_id}/results`;
    const motUrl = `/api/jobs/${job.job_id}/results.mot`;
    $("download-json").href = jsonUrl;
    $("download-json").setAttribute("download", `psotrack-${shortId(job.job_id)}.json`);
    $("download-mot").href = motUrl;
    $("download-mot").setAttribute("download", `psotrack-${shortId(job.job_id)}.mot.txt`);
    renderResultsSummary();
    updateRetune();
    if (ACTIVE.has(job.status)) {
      // The server gives results once a job ends; until then show its frames as they are tracked.
      setDownloadsEnabled(false);
      setNote(`Tracking… boxes appear here when the job ends. Meanwhile you can step through the frames tracked so far.`);
      results.doc = null;
      results.loadedFor = null;
      setupScrubber(Math.max(1, job.frames_done));
      return;
    }
    if (results.loadedFor === job.job_id && results.doc) return;
    try {
      const doc = await api(jsonUrl);
      if (results.job !== job && results.jobId !== job.job_id) return;
      results.doc = doc;
      results.loadedFor = job.job_id;
      if (doc.video && doc.video.width && !videoById(job.video_id)) {
        results.video = { ...results.video, width: doc.video.width, height: doc.video.height, frames: doc.video.frames };
      }
      indexResults(doc);
      setDownloadsEnabled(true);
      if (!results.userMoved) results.frame = 0;  // watched it run: now browse it from the start
      const partial = doc.complete === false ? ` Partial results: the job stopped after ${doc.frames.length} frames.` : "";
      setNote(`${job.status === "done" ? "Done." : `Job ${job.status}.`}${partial}`);
      setupScrubber(doc.frames.length);
      renderLegend();
      renderParamChanges();
    } catch (error) {
      setDownloadsEnabled(false);
      setNote(`No results: ${error.detail}`, "error");
      setupScrubber(Math.max(1, job.frames_done));
    }
    renderResultsSummary();
  }

  function setDownloadsEnabled(enabled) {
    for (const id of ["download-json", "download-mot"]) {
      const link = $(id);
      link.classList.toggle("disabled", !enabled);
      if (enabled) link.removeAttribute("aria-disabled");
      else link.setAttribute("aria-disabled", "true");
    }
  }

  function setNote(text, kind = "") {
    const node = $("results-note");
    node.textContent = text;
    node.className = `message ${kind}`;
  }

  function renderResultsSummary() {
    const job = results.job;
    const doc = results.doc;
    const v = results.video;
    const bits = [`${jobTitle(job)} (${v.width}×${v.height})`, `job ${shortId(job.job_id)}`, `${job.preset} preset`, job.status];
    if (doc) {
      bits.push(`${doc.frames.length} frames`, `${doc.tracks.length} track${doc.tracks.length === 1 ? "" : "s"}`);
      if (doc.timing) bits.push(`${fmt(doc.timing.frames_per_second)} fps (${fmt(doc.timing.ms_per_frame)} ms per frame)`);
    }
    $("results-summary").textContent = bits.join(" · ");
  }

  /** Per-track series (fitness, centre) indexed by frame, for the plots. */
  function indexResults(doc) {
    const series = new Map();
    const values = [];
    for (const frame of doc.frames) {
      for (const t of frame.tracks) {
        if (!series.has(t.id)) series.set(t.id, []);
        series.get(t.id).push({ frame: frame.frame, box: t.box, fitness: t.fitness, state: t.state });
        if (Number.isFinite(t.fitness)) values.push(t.fitness);
      }
    }
    results.series = series;
    // The plot's top is a high percentile, not the maximum: a track's first frame scores its
    // window against itself (a huge fitness) and would flatten everything else.
    values.sort((a, b) => a - b);
    results.maxFitness = values.length ? values[Math.floor(0.97 * (values.length - 1))] : 0;
  }

  function setupScrubber(count) {
    slider.max = String(Math.max(0, count - 1));
    slider.setAttribute("aria-valuetext", "");
    const frame = Math.min(results.frame, Math.max(0, count - 1));
    showFrame(frame);
  }

  function frameCount() { return Number(slider.max) + 1; }

  /** A frame the user asked for (as opposed to following a running job's newest frame). */
  function userSeek(index) {
    results.userMoved = true;
    showFrame(index);
  }

  function showFrame(index) {
    const n = frameCount();
    index = Math.max(0, Math.min(n - 1, Math.round(index)));
    results.frame = index;
    slider.value = String(index);
    const label = `frame ${index} / ${n - 1}`;
    $("frame-label").textContent = label;
    slider.setAttribute("aria-valuetext", label);
    $("frame-prev").disabled = index <= 0;
    $("frame-next").disabled = index >= n - 1;
    requestFrameImage(index);
    drawPlots();
  }

  async function requestFrameImage(index) {
    results.wanted = index;
    if (results.loading) return;
    results.loading = true;
    try {
      for (;;) {
        const target = results.wanted;
        const videoId = results.video.video_id;
        let image = null;
        try { image = await getFrame(videoId, target); } catch (error) { setNote(`Frame ${target}: ${error.detail}`, "error"); }
        if (results.wanted !== target || results.video.video_id !== videoId) continue;
        results.image = image;
        results.imageIndex = target;
        drawFrame();
        drawPathPlot();
        for (let k = 1; k <= 3; k += 1) if (target + k < frameCount()) getFrame(videoId, target + k).catch(() => {});
        break;
      }
    } finally {
      results.loading = false;
    }
  }

  function drawFrame() {
    const v = results.video;
    const { w, h, scale } = fitCanvas(frameCanvas, v.width, v.height, Math.max(240, window.innerHeight * 0.62));
    const ctx = frameCanvas.getContext("2d");
    ctx.fillStyle = "#111";
    ctx.fillRect(0, 0, w, h);
    if (results.image) ctx.drawImage(results.image, 0, 0, w, h);
    const index = results.imageIndex;
    const frame = results.doc && results.doc.frames[index];
    const tracks = frame ? frame.tracks : [];
    const showLost = $("show-lost").checked;
    const showIds = $("show-ids").checked;
    const dpr = window.devicePixelRatio || 1;
    const line = Math.max(2, Math.round(2 * dpr));
    let described = [];
    // Lost boxes first, so that a tracked box is never drawn under a faint one.
    const ordered = [...tracks].sort((a, b) => (a.state === "tracked") - (b.state === "tracked"));
    for (const t of ordered) {
      const lost = t.state !== "tracked";
      if (lost && !showLost) continue;
      const [x, y, bw, bh] = t.box;
      const colour = trackColour(t.id);
      ctx.save();
      ctx.strokeStyle = colour;
      ctx.lineWidth = line;
      if (lost) {
        ctx.globalAlpha = 0.45;
        ctx.setLineDash([6 * dpr, 5 * dpr]);
      }
      ctx.strokeRect(x * scale, y * scale, bw * scale, bh * scale);
      if (showIds) {
        const text = `${t.id}${lost ? " lost" : ""}`;
        ctx.setLineDash([]);
        ctx.font = `bold ${Math.round(12 * dpr)}px system-ui, sans-serif`;
        const tw = ctx.measureText(text).width + 6 * dpr;
        const th = 16 * dpr;
        const lx = Math.min(Math.max(0, x * scale), w - tw);
        const ly = y * scale - th >= 0 ? y * scale - th : Math.max(0, y * scale) + line;
        ctx.fillStyle = colour;
        ctx.fillRect(lx, ly, tw, th);
        ctx.fillStyle = "#000";
        ctx.fillText(text, lx + 3 * dpr, ly + 12 * dpr);
      }
      ctx.restore();
      described.push(`track ${t.id} ${t.state} at x ${Math.round(x)}, y ${Math.round(y)}, ${Math.round(bw)} by ${Math.round(bh)}`);
    }
    frameCanvas.dataset.frame = String(index);
    frameCanvas.dataset.scale = String(scale);
    frameCanvas.setAttribute("aria-label", `Frame ${index}: ${described.length ? described.join("; ") : "no boxes"}`);
  }

  function renderLegend() {
    const doc = results.doc;
    const items = (doc ? doc.tracks : []).map((t) => el("li", { "data-track-id": t.id },
      el("span", { class: "swatch", style: `background:${trackColour(t.id)}`, "aria-hidden": "true" }),
      el("span", { text: `id ${t.id}: frames ${t.first_frame}–${t.last_frame}` }),
      el("button", { type: "button", class: "link-button", text: "go to start", "aria-label": `Go to the first frame of track ${t.id}`,
                     onclick: () => userSeek(t.first_frame) })));
    if (doc && !items.length) items.push(el("li", { text: "No tracks were found in this clip." }));
    $("track-legend").replaceChildren(...items);
  }

  function renderParamChanges() {
    const changes = (results.doc && results.doc.param_changes) || [];
    const items = [];
    let previous = null;
    for (const change of changes) {
      if (previous === null) {
        const preset = results.job ? results.job.preset : "";
        const edited = state.catalog ? state.catalog.params.filter((p) => p.presets[preset] !== undefined && p.presets[preset] !== change.params[p.name]) : [];
        const text = edited.length ? `changed from the ${preset} preset: ${edited.map((p) => `${p.name} = ${change.params[p.name]}`).join(", ")}`
                                   : `the ${preset} preset unchanged`;
        items.push(el("li", {}, el("strong", { text: `frame ${change.frame}: ` }), `started with ${text}`));
      } else {
        const diff = Object.keys(change.params).filter((k) => JSON.stringify(change.params[k]) !== JSON.stringify(previous[k]));
        items.push(el("li", {}, el("strong", { text: `frame ${change.frame}: ` }),
          diff.length ? diff.map((k) => `${k} ${previous[k]} → ${change.params[k]}`).join(", ") : "no change",
          " ", el("button", { type: "button", class: "link-button", text: "show", "aria-label": `Go to frame ${change.frame}`,
                              onclick: () => userSeek(change.frame) })));
      }
      previous = { ...(previous || {}), ...change.params };
    }
    $("param-changes").replaceChildren(...items);
    $("param-changes-none").hidden = changes.length > 1;
  }

  // Plots (drawn by hand: small and dependency-free) ------------------------------------

  function drawPlots() {
    drawFitnessPlot();
    drawPathPlot();
  }

  function plotFrame(canvas, aspectW, aspectH) {
    const { w, h } = fitCanvas(canvas, aspectW, aspectH, 260);
    const ctx = canvas.getContext("2d");
    const dpr = window.devicePixelRatio || 1;
    ctx.fillStyle = "#15181d";
    ctx.fillRect(0, 0, w, h);
    return { ctx, w, h, dpr };
  }

  const fitnessPad = (dpr) => ({ l: 38 * dpr, r: 8 * dpr, t: 10 * dpr, b: 22 * dpr });

  function drawFitnessPlot() {
    const canvas = $("fitness-plot");
    const { ctx, w, h, dpr } = plotFrame(canvas, 16, 9);
    const pad = fitnessPad(dpr);
    const n = Math.max(1, frameCount() - 1);
    const doc = results.doc;
    const threshold = doc && doc.params ? doc.params.fitness_threshold : undefined;
    const yMax = Math.max(1, results.maxFitness || 0, Number.isFinite(threshold) ? threshold : 0) * 1.15;
    const X = (f) => pad.l + ((w - pad.l - pad.r) * f) / n;
    const Y = (v) => h - pad.b - ((h - pad.t - pad.b) * v) / yMax;
    ctx.font = `${Math.round(10 * dpr)}px system-ui, sans-serif`;
    ctx.fillStyle = "#9aa3ad";
    ctx.strokeStyle = "#3a4049";
    ctx.lineWidth = 1;
    for (let i = 0; i <= 4; i += 1) {
      const v = (yMax * i) / 4;
      ctx.beginPath(); ctx.moveTo(pad.l, Y(v)); ctx.lineTo(w - pad.r, Y(v)); ctx.stroke();
      ctx.fillText(v.toFixed(1), 4 * dpr, Y(v) + 3 * dpr);
    }
    for (let i = 0; i <= 4; i += 1) {
      const f = Math.round((n * i) / 4);
      ctx.fillText(String(f), Math.min(w - 24 * dpr, X(f) - 4 * dpr), h - 6 * dpr);
    }
    if (Number.isFinite(threshold)) {
      ctx.save(); ctx.setLineDash([4 * dpr, 4 * dpr]); ctx.strokeStyle = "#8a929c";
      ctx.beginPath(); ctx.moveTo(pad.l, Y(threshold)); ctx.lineTo(w - pad.r, Y(threshold)); ctx.stroke(); ctx.restore();
    }
    if (results.series) {
      for (const [id, points] of results.series) {
        ctx.save();
        ctx.strokeStyle = trackColour(id);
        ctx.lineWidth = 1.5 * dpr;
        let prev = null;
        ctx.fillStyle = trackColour(id);
        for (const p of points) {
          if (!Number.isFinite(p.fitness)) { prev = null; continue; }
          const clipped = p.fitness > yMax;
          const value = Math.min(p.fitness, yMax);
          if (prev && p.frame === prev.frame + 1) {
            ctx.globalAlpha = p.state === "tracked" ? 1 : 0.35;
            ctx.beginPath(); ctx.moveTo(X(prev.frame), Y(prev.value)); ctx.lineTo(X(p.frame), Y(value)); ctx.stroke();
          }
          if (clipped) {  // off the scale: a small arrow at the top
            ctx.globalAlpha = 1;
            ctx.beginPath(); ctx.moveTo(X(p.frame) - 4 * dpr, Y(yMax) + 6 * dpr); ctx.lineTo(X(p.frame) + 4 * dpr, Y(yMax) + 6 * dpr);
            ctx.lineTo(X(p.frame), Y(yMax)); ctx.closePath(); ctx.fill();
          }
          prev = { frame: p.frame, value };
        }
        ctx.restore();
      }
    } else {
      ctx.fillText(results.job && ACTIVE.has(results.job.status) ? "fitness appears when the job ends" : "no results", pad.l + 8 * dpr, pad.t + 14 * dpr);
    }
    ctx.strokeStyle = "#e8ecf1";
    ctx.lineWidth = 1 * dpr;
    ctx.beginPath(); ctx.moveTo(X(results.frame), pad.t); ctx.lineTo(X(results.frame), h - pad.b); ctx.stroke();
  }

  function drawPathPlot() {
    const canvas = $("path-plot");
    const v = results.video || { width: 16, height: 9 };
    const { ctx, w, h, dpr } = plotFrame(canvas, v.width, v.height);
    const s = w / v.width;
    if (results.image) {
      ctx.globalAlpha = 0.3;
      ctx.drawImage(results.image, 0, 0, w, h);
      ctx.globalAlpha = 1;
    }
    if (!results.series) return;
    for (const [id, points] of results.series) {
      ctx.save();
      ctx.strokeStyle = ctx.fillStyle = trackColour(id);
      ctx.lineWidth = 1.5 * dpr;
      let prev = null;
      for (const p of points) {
        const cx = (p.box[0] + p.box[2] / 2) * s;
        const cy = (p.box[1] + p.box[3] / 2) * s;
        if (prev && p.frame === prev.frame + 1) {
          ctx.globalAlpha = p.state === "tracked" ? 1 : 0.3;
          ctx.beginPath(); ctx.moveTo(prev.cx, prev.cy); ctx.lineTo(cx, cy); ctx.stroke();
        }
        if (p.frame === results.frame) {
          ctx.globalAlpha = 1;
          ctx.beginPath(); ctx.arc(cx, cy, 4 * dpr, 0, Math.PI * 2); ctx.fill();
        }
        prev = { frame: p.frame, cx, cy };
      }
      ctx.restore();
    }
  }

  // Seeking by clicking (or dragging) on the fitness plot.
  (() => {
    const canvas = $("fitness-plot");
    let down = false;
    const seek = (event) => {
      const rect = canvas.getBoundingClientRect();
      const dpr = window.devicePixelRatio || 1;
      const pad = fitnessPad(dpr);
      const x = (event.clientX - rect.left) * (canvas.width / rect.width);
      const f = ((x - pad.l) / (canvas.width - pad.l - pad.r)) * Math.max(1, frameCount() - 1);
      userSeek(f);
    };
    canvas.addEventListener("pointerdown", (e) => { down = true; canvas.setPointerCapture(e.pointerId); seek(e); });
    canvas.addEventListener("pointermove", (e) => { if (down) seek(e); });
    canvas.addEventListener("pointerup", () => { down = false; });
  })();

  slider.addEventListener("input", () => userSeek(Number(slider.value)));
  $("frame-prev").addEventListener("click", () => userSeek(results.frame - 1));
  $("frame-next").addEventListener("click", () => userSeek(results.frame + 1));
  $("show-lost").addEventListener("change", drawFrame);
  $("show-ids").addEventListener("change", drawFrame);

  document.addEventListener("keydown", (event) => {
    if (!results.jobId || event.altKey || event.ctrlKey || event.metaKey) return;
    if (event.key !== "ArrowLeft" && event.key !== "ArrowRight") return;
    const target = event.target;
    // Inputs (the slider included) handle their own arrow keys.
    if (target && (target.closest("input, select, textarea, [contenteditable]") || target.isContentEditable)) return;
    event.preventDefault();
    userSeek(results.frame + (event.key === "ArrowLeft" ? -1 : 1));
  });

  // Downloads with a token cannot be plain links: fetch them and save the blob.
  for (const id of ["download-json", "download-mot"]) {
    $(id).addEventListener("click", async (event) => {
      const link = event.currentTarget;
      if (link.classList.contains("disabled")) { event.preventDefault(); return; }
      if (!token) return;
      event.preventDefault();
      try {
        const response = await api(link.getAttribute("href"), { raw: true });
        const url = URL.createObjectURL(await response.blob());
        const a = el("a", { href: url, download: link.getAttribute("download") });
        document.body.append(a); a.click(); a.remove();
        setTimeout(() => URL.revokeObjectURL(url), 10000);
      } catch (error) {
        setNote(`Download failed: ${error.detail}`, "error");
      }
    });
  }

  /** Keep the open results in step with the polled job. */
  function onJobsUpdated() {
    if (!results.jobId) return;
    const job = state.jobs.get(results.jobId);
    if (!job) return;
    const wasActive = results.job && ACTIVE.has(results.job.status);
    results.job = job;
    if (ACTIVE.has(job.status)) {
      const n = Math.max(1, job.frames_done);
      if (n !== frameCount()) {
        const atEnd = results.frame >= frameCount() - 1;
        slider.max = String(n - 1);
        showFrame(atEnd ? n - 1 : results.frame);  // follow the live edge unless the user moved back
      }
      renderResultsSummary();
    } else if (wasActive || results.loadedFor !== job.job_id) {
      loadResultsDoc();
    }
    if (wasActive !== ACTIVE.has(job.status)) updateRetune();
  }

  // Retuning a running job: PATCH /api/jobs/{id}/params, applied from its next frame.

  function updateRetune() {
    const form = $("retune-form");
    const job = results.job;
    const show = Boolean(job && ACTIVE.has(job.status) && state.catalog);
    form.hidden = !show;
    if (!show) return;
    const select = $("retune-name");
    if (!select.options.length) {
      select.replaceChildren(...state.catalog.params.map((p) => el("option", { value: p.name, text: p.name })));
      select.value = "particles";
    }
    showRetuneRange();
  }

  function showRetuneRange() {
    const info = state.catalog && state.catalog.params.find((p) => p.name === $("retune-name").value);
    if (!info) return;
    const now = results.job && results.job.params ? results.job.params[info.name] : undefined;
    $("retune-range").textContent = `${info.description}. Allowed: ${info.range}.` +
      (now !== undefined ? ` Now: ${now}.` : "");
    $("retune-value").placeholder = now !== undefined ? String(now) : "";
  }

  $("retune-name").addEventListener("change", () => { $("retune-value").value = ""; showRetuneRange(); });
  $("retune-form").addEventListener("submit", async (event) => {
    event.preventDefault();
    const info = state.catalog.params.find((p) => p.name === $("retune-name").value);
    const message = $("retune-message");
    const text = $("retune-value").value.trim();
    let value = text;
    if (info.type === "bool") value = /^(true|1|yes|on)$/i.test(text) ? true : /^(false|0|no|off)$/i.test(text) ? false : text;
    else if (info.type !== "str" && text !== "" && Number.isFinite(Number(text))) value = Number(text);
    try {
      const answer = await api(`/api/jobs/${results.jobId}/params`, { method: "PATCH", body: { [info.name]: value } });
      message.className = "message ok";
      message.textContent = `${info.name} = ${answer.params[info.name]} from the next frame on.`;
      $("retune-value").removeAttribute("aria-invalid");
    } catch (error) {
      message.className = "message error";
      message.textContent = error.detail;
      $("retune-value").setAttribute("aria-invalid", "true");
    }
  });

  // ---------------------------------------------------------------------------------
  // 5. Live viewer

  async function loadViewer() {
    const message = $("viewer-message");
    const wrap = $("viewer-frame-wrap");
    let info = null;
    try { info = await api("/api/viewer"); } catch (_) { info = null; }
    const host = window.location.hostname || "127.0.0.1";
    if (info && info.enabled) {
      const url = info.url || `${window.location.protocol}//${host}:${info.port || 8080}/`;
      message.replaceChildren("The live viser viewer shows every particle's window, the candidates and the trails. ",
        el("a", { href: url, target: "_blank", rel: "noopener", text: "Open it in a new tab" }), ".");
      if (!wrap.querySelector("iframe")) {
        wrap.append(el("iframe", { src: url, title: "Live viser viewer", loading: "lazy", allow: "fullscreen" }));
      }
      wrap.hidden = false;
      $("viewer-link").href = url;
      $("viewer-link").target = "_blank";
    } else {
      const url = `${window.location.protocol}//${host}:8080/`;
      message.replaceChildren(info ? "The live viewer is not running on this server (it was started with --no-viewer). " :
        "Could not ask the server about the live viewer. ",
        "When it runs it is usually at ", el("a", { href: url, target: "_blank", rel: "noopener", text: url }), ".");
      wrap.hidden = true;
    }
  }

  // ---------------------------------------------------------------------------------
  // Start

  async function loadHealth() {
    try {
      const health = await api("/api/health");
      serverVersion = health.version || "";
      setServerStatus(true);
      $("version").textContent = serverVersion ? `psotrack ${serverVersion}.` : "";
    } catch (_) { /* shown in the header */ }
  }

  function refreshAll() {
    loadHealth();
    loadVideos();
    loadCatalog();
    loadViewer();
    schedulePoll(0);
  }

  let resizeTimer = null;
  window.addEventListener("resize", () => {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(() => {
      drawInit();
      if (results.jobId) { drawFrame(); drawPlots(); }
    }, 100);
  });

  refreshAll();
})();
