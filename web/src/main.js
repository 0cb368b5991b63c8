// softex studio: the page. Editor on the left, the live three.js view and softex's own
// rendered image on the right; the softex core runs in a worker (worker.js).
//
// Contract for tests (docs/studio.md): `#example=NAME` opens examples/NAME.toml;
// `document.body.dataset.ready` is "1" once the surface is on screen and after each remesh
// settles ("0" while one is pending); errors are listed in `#errors`, each with its
// `line:column`; `window.softexStudio` is the scripting interface below.

import { createEditor } from "./editor.js";
import { Viewport } from "./viewport.js";

const $ = (id) => document.getElementById(id);

// ---------------------------------------------------------------------------------------------
// The worker: one request at a time, answered in order.

let worker = null;
let nextId = 1;
const pending = new Map();

function startWorker() {
  worker = new Worker(new URL("worker.js", import.meta.url), { type: "module" });
  worker.onmessage = (event) => {
    const { id, ...reply } = event.data;
    const p = pending.get(id);
    pending.delete(id);
    if (reply.ok) p.resolve(reply);
    else p.reject(reply);
  };
  worker.onerror = (e) => console.error("softex worker:", e.message);
}

function call(op, args = {}) {
  return new Promise((resolve, reject) => {
    const id = nextId++;
    pending.set(id, { resolve, reject });
    worker.postMessage({ id, op, ...args });
  });
}

// ---------------------------------------------------------------------------------------------
// State.

const state = {
  origin: "default.toml",
  json: false,
  time: 0,
  info: null, // the last good scene's facts (crates/softex-wasm/src/info.rs)
  stats: null, // the last mesh's polygonizer statistics
  timings: null, // the last update's phases, ms
  errors: [],
  errorsFrom: null, // "load" (the text) or "time" (the scene at this time)
  playing: false,
  rendered: null, // {width, height} of the last Render
};

// The latest request wins: while the worker is busy, newer edits replace the waiting one.
let busy = false;
let waiting = null;
let pumpQueued = false;
let onSettled = [];

function setReady(ready) {
  document.body.dataset.ready = ready ? "1" : "0";
}

/// Ask for a new mesh: `kind` "load" (text changed) or "time"; `preview` uses a coarser cell
/// (while a handle is dragged), refined when the drag ends.
function schedule(kind, { preview = false } = {}) {
  setReady(false);
  const request = { kind, preview, editAt: performance.now() };
  if (waiting && waiting.kind === "load") request.kind = "load";
  waiting = request;
  // In a microtask, so that changes made together (an edit and its drag) make one request.
  if (!busy && !pumpQueued) {
    pumpQueued = true;
    queueMicrotask(() => {
      pumpQueued = false;
      if (!busy) pump();
    });
  }
}

async function pump() {
  if (!waiting) return;
  const request = waiting;
  waiting = null;
  busy = true;
  const [width, height] = viewport.size();
  // The mesh's cell: `softex mesh`'s default ÷ the chosen detail; twice that while dragging.
  const detail = Number($("detail").value) / (request.preview ? 2 : 1);
  try {
    const args = { time: state.time, width, height, detail };
    const reply =
      request.kind === "load"
        ? await call("load", { ...args, text: editor.getText(), origin: state.origin, json: state.json })
        : await call("time", args);
    apply(reply, request);
  } catch (reply) {
    showErrors(reply.errors || [{ line: 0, column: 0, message: String(reply), text: String(reply) }]);
    state.errorsFrom = request.kind;
    if (reply.fatal) {
      // A panic in the core (a bug): start a fresh worker; the next edit reloads the text.
      console.error("softex core failed:", reply.errors[0].message);
      worker.terminate();
      startWorker();
    }
  }
  busy = false;
  if (waiting) {
    pump();
  } else {
    await nextFrame();
    if (!waiting && !busy) {
      setReady(true);
      const settled = onSettled;
      onSettled = [];
      settled.forEach((f) => f());
    }
  }
}

const nextFrame = () => new Promise((r) => requestAnimationFrame(() => r()));

function apply(reply, request) {
  const t0 = performance.now();
  const { info, stats, mesh, timings } = reply;
  state.info = info;
  state.stats = { ...stats, preview: request.preview };
  // One draw for the lot (a draw costs milliseconds on a software GL).
  viewport.batch(() => {
    viewport.setSceneCamera(info.camera);
    viewport.setLighting(info);
    viewport.setMesh(mesh);
    viewport.setKeys(info.keys);
  });
  timings.uploadMs = performance.now() - t0;
  timings.editToMeshMs = performance.now() - request.editAt;
  state.timings = timings;
  // A new time does not fix broken text: its errors stay until the text reads again.
  if (request.kind === "load" || state.errorsFrom === "time") showErrors([]);
  updateTimeline();
  $("stats").textContent =
    `${stats.vertices.toLocaleString()} vertices, ${stats.triangles.toLocaleString()} triangles, ` +
    `${stats.components} component${stats.components === 1 ? "" : "s"}, cell ${stats.cell.toPrecision(3)}` +
    `${request.preview ? " (preview)" : ""} · ${timings.editToMeshMs.toFixed(0)} ms`;
}

function showErrors(errors) {
  state.errors = errors;
  const list = $("errors");
  list.replaceChildren(
    ...errors.map((e) => {
      const li = document.createElement("li");
      const at = document.createElement("span");
      at.className = "at";
      at.textContent = e.line > 0 ? `${e.line}:${e.column}` : "–";
      li.append(at, " ", e.path ? `in \`${e.path}\`: ${e.message}` : e.message);
      return li;
    }),
  );
  list.hidden = errors.length === 0;
  editor.showErrors(errors);
}

// ---------------------------------------------------------------------------------------------
// Time.

function updateTimeline() {
  const info = state.info;
  const animated = info && info.animated;
  $("timeline").hidden = !animated;
  if (!animated) return;
  const slider = $("time");
  slider.max = String(info.duration);
  slider.step = String(1 / info.fps);
  if (Number(slider.value) !== state.time) slider.value = String(state.time);
  $("time-label").textContent = `${state.time.toFixed(2)} s`;
}

function setTime(t) {
  state.time = Number(t);
  $("time-label").textContent = `${state.time.toFixed(2)} s`;
  schedule("time");
}

let playStart = 0;
function play() {
  state.playing = !state.playing;
  $("play").textContent = state.playing ? "Pause" : "Play";
  if (!state.playing) return;
  playStart = performance.now() - state.time * 1000;
  const tick = () => {
    if (!state.playing) return;
    const d = state.info ? state.info.duration : 0;
    if (d > 0 && !busy) {
      const t = ((performance.now() - playStart) / 1000) % d;
      $("time").value = String(t);
      setTime(t);
    }
    requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
}

// ---------------------------------------------------------------------------------------------
// Dragging a key: rewrite its `position = [...]` in the text, remesh at preview quality while
// the handle moves, exactly when it is let go.

function formatNumber(x) {
  const s = (Math.round(x * 1e4) / 1e4).toString();
  return s.includes(".") || s.includes("e") ? s : `${s}.0`;
}

function onDrag(index, position, done) {
  const key = state.info && state.info.keys[index];
  if (!key || !key.draggable) return;
  const text = `[${position.map(formatNumber).join(", ")}]`;
  const delta = text.length - (key.end - key.start);
  editor.replace(key.start, key.end, text);
  // Keep every key's place in the text up to date until the worker's next answer.
  for (const k of state.info.keys) {
    if (k.start > key.start) {
      k.start += delta;
      k.end += delta;
    }
  }
  key.end = key.start + text.length;
  schedule("load", { preview: !done });
}

// ---------------------------------------------------------------------------------------------
// Render, downloads.

async function renderFinal() {
  const [width, height] = viewport.size();
  const ask = { width, height, camera: viewport.currentCamera() };
  const renderer = $("renderer").value;
  if (renderer) ask.renderer = renderer;
  $("render").disabled = true;
  $("final-status").textContent = "rendering…";
  try {
    const reply = await call("render", { ask });
    const canvas = $("final");
    canvas.width = reply.width;
    canvas.height = reply.height;
    const ctx = canvas.getContext("2d");
    ctx.putImageData(new ImageData(new Uint8ClampedArray(reply.rgba.buffer), reply.width, reply.height), 0, 0);
    canvas.hidden = false;
    const s = reply.stats;
    $("final-status").textContent = `${s.renderer}, ${s.width}×${s.height}, ${s.samples} samples, ${reply.ms.toFixed(0)} ms`;
    state.rendered = { width: reply.width, height: reply.height };
    return state.rendered;
  } catch (reply) {
    const message = reply.errors ? reply.errors[0].text : String(reply);
    $("final-status").textContent = `render failed: ${message}`;
    if (reply.fatal) {
      worker.terminate();
      startWorker();
      schedule("load");
    }
    throw new Error(message);
  } finally {
    $("render").disabled = false;
  }
}

function download(name, bytes, type) {
  const url = URL.createObjectURL(new Blob([bytes], { type }));
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}

const stem = () => state.origin.replace(/\.(toml|json)$/, "").replace(/.*\//, "");

// ---------------------------------------------------------------------------------------------
// Examples.

let examples = [];

async function openExample(name) {
  const ex = examples.find((e) => e.name === name);
  let text;
  if (ex) {
    text = await (await fetch(`examples/${ex.file}`)).text();
    state.origin = ex.file;
    state.json = ex.file.endsWith(".json");
  } else {
    if (name) console.warn(`no example called ${name}; showing the default scene`);
    text = (await call("default_scene")).text;
    state.origin = "default.toml";
    state.json = false;
  }
  $("examples").value = ex ? ex.name : "";
  state.time = 0;
  viewport.sceneCamera = null; // a new scene: take its camera
  editor.setText(text, state.json);
}

function exampleFromHash() {
  const m = /(?:^#|&)example=([^&]+)/.exec(location.hash);
  return m ? decodeURIComponent(m[1]) : "";
}

// ---------------------------------------------------------------------------------------------
// Start.

startWorker();
setReady(false);
// A drag's own edits are scheduled by onDrag (at preview quality).
const editor = createEditor($("editor"), (_text, transactions) => {
  if (!transactions.some((tr) => tr.isUserEvent("input.drag"))) schedule("load");
});
const viewport = new Viewport($("view"), onDrag);

window.softexStudio = {
  setSceneText(text) {
    editor.setText(text, state.json);
  },
  getSceneText: () => editor.getText(),
  setTime(t) {
    $("time").value = String(t);
    setTime(t);
  },
  getMeshStats() {
    if (!state.stats) return null;
    const { vertices, triangles, components, cell, preview } = state.stats;
    return { vertices, triangles, components, cell, preview, timings: state.timings, errors: state.errors };
  },
  renderFinal,
  // Beyond the contract, for tests and tools:
  getHandles: () => viewport.handleScreenPositions(),
  getSceneInfo: () => state.info,
  /// Move key `index` as a handle drag does (`done`: the drag ends, exact remesh).
  dragKey: (index, position, done = true) => onDrag(index, position, done),
  /// The live view's camera as a scene file's `[camera]` (what Render renders).
  getViewCamera: () => viewport.currentCamera(),
  /// Resolves once the current remesh has settled (ready is "1").
  settled: () => new Promise((r) => (document.body.dataset.ready === "1" ? r() : onSettled.push(r))),
};

$("time").addEventListener("input", (e) => setTime(e.target.value));
$("detail").addEventListener("change", () => schedule("time"));
$("play").addEventListener("click", play);
$("render").addEventListener("click", () => renderFinal().catch(() => {}));
$("dl-scene").addEventListener("click", () =>
  download(`${stem()}.${state.json ? "json" : "toml"}`, editor.getText(), "text/plain"),
);
$("dl-glb").addEventListener("click", async () => download(`${stem()}.glb`, (await call("glb")).bytes, "model/gltf-binary"));
$("dl-png").addEventListener("click", async () => {
  try {
    download(`${stem()}.png`, (await call("png")).bytes, "image/png");
  } catch (reply) {
    $("final-status").textContent = reply.errors[0].text;
  }
});
$("examples").addEventListener("change", (e) => {
  location.hash = e.target.value ? `example=${encodeURIComponent(e.target.value)}` : "";
});
window.addEventListener("hashchange", () => openExample(exampleFromHash()));

(async () => {
  examples = await (await fetch("examples/index.json")).json();
  const select = $("examples");
  select.append(
    new Option("default scene", ""),
    ...examples.map((e) => new Option(e.name, e.name)),
  );
  await openExample(exampleFromHash());
})();
