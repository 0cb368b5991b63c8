// Bundle softex studio into dist/ (run by scripts/build-web.sh after wasm-bindgen has written
// pkg/): main.js and worker.js bundled by esbuild, index.html, the .wasm, and every scene of
// examples/ with an index (dist/examples/index.json: [{name, file}], name = path without the
// extension, so `#example=fig3-merging-slices` opens examples/fig3-merging-slices.toml).
import * as esbuild from "esbuild";
import fs from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const dist = path.join(here, "dist");
const examplesDir = path.join(here, "..", "examples");
const wasm = path.join(here, "pkg", "softex_wasm_bg.wasm");

if (!fs.existsSync(wasm)) {
  console.error(`build.mjs: ${wasm} is missing: run bash scripts/build-web.sh`);
  process.exit(1);
}
fs.rmSync(dist, { recursive: true, force: true });
fs.mkdirSync(path.join(dist, "examples"), { recursive: true });

await esbuild.build({
  entryPoints: [path.join(here, "src", "main.js"), path.join(here, "src", "worker.js")],
  outdir: dist,
  bundle: true,
  format: "esm",
  target: "es2022",
  minify: true,
  sourcemap: "linked",
  legalComments: "linked",
  logLevel: "warning",
});
fs.copyFileSync(path.join(here, "index.html"), path.join(dist, "index.html"));
fs.copyFileSync(wasm, path.join(dist, "softex_wasm_bg.wasm"));

// Every scene file under examples/ (one level of sub-folders: the tutorial's steps).
const examples = [];
for (const dir of ["", ...fs.readdirSync(examplesDir).filter((d) => fs.statSync(path.join(examplesDir, d)).isDirectory())]) {
  for (const f of fs.readdirSync(path.join(examplesDir, dir)).sort()) {
    if (!/\.(toml|json)$/.test(f)) continue;
    const file = dir ? `${dir}/${f}` : f;
    // Scenes whose keys come from particle files ([[particles]]) are left out: the page has no
    // file system to read them from (the core in WebAssembly gets no files).
    if (/^\s*\[\[particles\]\]/m.test(fs.readFileSync(path.join(examplesDir, file), "utf8"))) continue;
    fs.mkdirSync(path.join(dist, "examples", dir), { recursive: true });
    fs.copyFileSync(path.join(examplesDir, file), path.join(dist, "examples", file));
    examples.push({ name: file.replace(/\.(toml|json)$/, ""), file });
  }
}
fs.writeFileSync(path.join(dist, "examples", "index.json"), JSON.stringify(examples, null, 1) + "\n");
const size = (f) => `${(fs.statSync(path.join(dist, f)).size / 1024).toFixed(0)} KiB`;
console.log(
  `build.mjs: web/dist: main.js ${size("main.js")}, worker.js ${size("worker.js")}, ` +
    `softex_wasm_bg.wasm ${size("softex_wasm_bg.wasm")}, ${examples.length} examples`,
);
