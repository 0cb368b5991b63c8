// The softex core (crates/softex-wasm) in a Web Worker, so that parsing, meshing and rendering
// never block the page. One request at a time: {id, op, ...} in, {id, ok, ...} out.
//
// Copies: the mesh's arrays are views into wasm memory (no copy inside wasm-bindgen); each is
// copied once here (`slice()`: wasm memory cannot be transferred, and the next call may grow
// it), and the copies are *transferred* to the page, which hands them to WebGL as they are.

import init, { Studio, default_scene_toml } from "../pkg/softex_wasm.js";

let studio = null;

const ready = init({ module_or_path: new URL("softex_wasm_bg.wasm", import.meta.url) }).then(() => {
  studio = new Studio();
});

const now = () => performance.now();

/// The current mesh's arrays, copied out of wasm memory once, and the list to transfer.
function meshArrays() {
  const t0 = now();
  const mesh = {
    positions: studio.positions().slice(),
    normals: studio.normals().slice(),
    fhc: studio.fhc().slice(),
    colors: studio.colors().slice(),
    indices: studio.indices().slice(),
    // Far from the origin the positions are relative to this point (softex's Mesh::origin).
    origin: Float64Array.from(studio.origin()),
  };
  const transfer = Object.values(mesh).map((a) => a.buffer);
  return { mesh, transfer, copyMs: now() - t0 };
}

/// Polygonize the current scene and package the result; `timings` gets the phases.
function remesh(detail, timings) {
  const t0 = now();
  const stats = JSON.parse(studio.polygonize(detail));
  timings.meshMs = now() - t0;
  const { mesh, transfer, copyMs } = meshArrays();
  timings.copyMs = copyMs;
  return { stats, mesh, transfer };
}

const ops = {
  default_scene() {
    return { result: { text: default_scene_toml() } };
  },
  // Read a scene at a time and mesh it.
  load({ text, origin, json, time, width, height, detail }) {
    const timings = {};
    const t0 = now();
    const info = JSON.parse(studio.load(text, origin, json, time, width, height));
    timings.parseMs = now() - t0;
    const { stats, mesh, transfer } = remesh(detail, timings);
    return { result: { info, stats, mesh, timings }, transfer };
  },
  // The same scene at another time.
  time({ time, width, height, detail }) {
    const timings = {};
    const t0 = now();
    const info = JSON.parse(studio.set_time(time, width, height));
    timings.parseMs = now() - t0;
    const { stats, mesh, transfer } = remesh(detail, timings);
    return { result: { info, stats, mesh, timings }, transfer };
  },
  render({ ask }) {
    const t0 = now();
    const stats = JSON.parse(studio.render(JSON.stringify(ask)));
    const rgba = studio.rgba().slice();
    return {
      result: { stats, rgba, width: stats.width, height: stats.height, ms: now() - t0 },
      transfer: [rgba.buffer],
    };
  },
  png() {
    const bytes = studio.png();
    return { result: { bytes }, transfer: [bytes.buffer] };
  },
  glb() {
    const bytes = studio.glb();
    return { result: { bytes }, transfer: [bytes.buffer] };
  },
};

self.onmessage = async (event) => {
  const { id, op, ...args } = event.data;
  await ready;
  try {
    const { result, transfer = [] } = ops[op](args);
    self.postMessage({ id, ok: true, ...result }, transfer);
  } catch (e) {
    // The core's errors come as a JSON array in a string; anything else is a bug (a panic
    // shows as a RuntimeError after the panic hook's console message).
    let errors;
    try {
      errors = JSON.parse(e);
    } catch {
      errors = [{ line: 0, column: 0, path: "", message: String(e), text: String(e) }];
    }
    const fatal = e instanceof WebAssembly.RuntimeError;
    self.postMessage({ id, ok: false, errors, fatal });
  }
};
