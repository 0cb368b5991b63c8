#!/usr/bin/env python3
"""Polygonizer benchmark: softex (Rust, `mesh-bench`) side by side with marching-cubes peers.

Run through `bench/run-mesh.sh`, which makes the venv, installs the peers and builds the
binary first.

Scenes (issue text): the three random scenes of the field benchmark (20, 200 and 2000 keys,
positions uniform in [0.2, 0.8]^3 from `np.random.default_rng(1)`, R = 0.2, 0.1, 0.05; drawn
by bench/softexbench/scenes.py, as for bench/field.py) and a 20-key helix: key i (i = 0..19, t = i/19) at
    (0.5 + 0.25 cos(4 pi t), 0.5 + 0.25 sin(4 pi t), 0.25 + 0.5 t),
two turns of radius 0.25 and pitch 0.25 about the vertical axis through (0.5, 0.5), R = 0.15.
Neighbouring keys are 0.164 apart, so the field midway between two of them is about 0.85
(> magic 0.5: they merge into one tube, about 0.075 thick); keys on consecutive turns are
0.25 apart vertically and stay separate (about 0.1 midway between turns). All scenes: Wyvill
kernel, strength 1, magic 0.5; the whole support lies in the unit cube.

Lattice: N = 129 and 257 points per axis over [0, 1]^3 (cell 1/128 and 1/256), points at
i / (N - 1). The peers see the whole N^3 volume; softex is given the lattice-aligned clip box
holding the field's support (see bench/src/bin/mesh-bench.rs), so its lattice corners are the
peers' points; the peers' extra points have F = 0. The script checks that every softex vertex
lies on a lattice edge of that lattice.

Timed:
  * softex: `Model::field` + `polygonize` into a reused mesh (keys in, indexed mesh with
    normals and <f,h,c> out), rayon pools of 1 and 2 threads.
  * numpy field: the field benchmark's splatting (`numpy_grid` from
    bench/softexbench/numpy_field.py) over the N^3 lattice, into a reused buffer.
  * scikit-image `measure.marching_cubes(vol, level=0.5, spacing=(h, h, h))` (method "lewiner",
    the default in 0.26; it converts the volume to float32 first, inside the timed call; returns
    vertices, faces, normals and values). End to end = numpy field + this.
  * VTK `vtkFlyingEdges3D` on a vtkImageData wrapping the volume (no copy), ComputeNormals on,
    ComputeScalars and ComputeGradients off: `Update()` only (after `Modified()`), with the SMP
    backend "Sequential" (1 thread, the wheel's default) and "STDThread" with 2 threads.
    Extraction alone, as the issue says: the field is not included.
  * PyMCubes `mcubes.marching_cubes(vol, 0.5)` (vertices and triangles only, no normals).
    End to end = numpy field + this.
Python-side work runs in this process (single-threaded except VTK with 2 threads); the Rust
binary runs as a subprocess, one thread count at a time (a warm-up run, then the timed one).
Rounds: after an untimed warm-up round, ROUNDS timed rounds each run every tool once, back to
back (numpy field, skimage, VTK 1 and 2 threads, PyMCubes, softex 1 and 2 threads); times are
medians over the rounds, and each ratio is the median of the rounds' own ratios, so that the
machine's drift during a run touches softex and the peers alike.

Untimed analysis of every mesh (numpy only): triangles, vertices, distinct vertex positions,
connected components (union-find over triangle vertex indices, vectorised: hooking and
pointer jumping), the same after welding vertices with equal positions, Euler characteristic
V - E + F, boundary edges (used by one triangle), degenerate triangles, surface area.

BENCH_SMOKE=1: the 20-key random scene and the helix at cell 1/128 only, one round (figures to
bench/out/smoke/BENCHMARKS.md).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from softexbench import env, report, scenes
from softexbench.machine import Run
from softexbench.numpy_field import numpy_grid
from softexbench.timing import timed_once

BIN = env.RELEASE / "mesh-bench"
OUT = env.OUT

RANDOM_SCENES = env.smoke_subset(scenes.SCENES)
CELLS = [int(c) for c in os.environ.get("MESH_BENCH_CELLS", "128" if env.SMOKE else "128,256").split(",")]
# Timed rounds (median): each round runs every tool once, one after the other, so that the
# machine's drift over a run (large on a shared VM) touches softex and the peers alike.
ROUNDS = env.reps("MESH_BENCH_ROUNDS", 7)
THREADS = [1, 2]
MAGIC = scenes.MAGIC

# Targets (issue), end to end, softex with 2 threads unless said.
TARGET_SKIMAGE = 10.0  # skimage end to end / softex >= 10
TARGET_RATE = 20e6  # triangles/s per core (1 thread; and 2 threads / 2 shown)
# Cross-check tolerances.
TRI_FACTOR = 1.1  # triangle counts agree within this factor
AREA_TOL = 0.03  # surface areas agree within 3 %
DISTANCE_TOL = 1e-3  # softex vertices: max |F(v) - magic| / |grad F(v)|, in cells
LATTICE_TOL = 1e-3  # softex vertices: two coordinates on the lattice, within this many cells


# ---------------------------------------------------------------------------------------------
# Scenes
# ---------------------------------------------------------------------------------------------


def scene_list():
    """(name, label, centres, radius, toml text) for each scene."""
    out = []
    for nkeys, radius in RANDOM_SCENES:
        centers = scenes.keys_for(nkeys)
        note = scenes.random_note(nkeys, radius) + " Written by bench/mesh.py."
        toml = scenes.wyvill_toml(centers, radius, note)
        out.append((f"random-{nkeys}", f"{nkeys} keys, R = {radius}", centers, radius, toml))
    c, r = scenes.helix_positions(), scenes.HELIX_R
    toml = scenes.wyvill_toml(c, r, scenes.helix_note() + " Written by bench/mesh.py.")
    out.append((f"helix-{scenes.HELIX_KEYS}", f"helix, {scenes.HELIX_KEYS} keys, R = {r}", c, r, toml))
    return out


# ---------------------------------------------------------------------------------------------
# Mesh analysis (numpy only)
# ---------------------------------------------------------------------------------------------


def union_find_components(nv: int, tris: np.ndarray) -> int:
    """Connected components of the vertices referenced by `tris` (edges: the triangles' sides),
    by vectorised union-find: hook every edge's larger root under its smaller root, then
    compress paths by pointer jumping, until no edge joins two roots."""
    if len(tris) == 0:
        return 0
    tris = tris.astype(np.int64, copy=False)
    a = np.concatenate([tris[:, 0], tris[:, 1]])
    b = np.concatenate([tris[:, 1], tris[:, 2]])
    parent = np.arange(nv, dtype=np.int64)
    while True:
        pa, pb = parent[a], parent[b]
        differ = pa != pb
        if not differ.any():
            break
        a, b = a[differ], b[differ]  # edges already inside one component stay so
        lo = np.minimum(pa[differ], pb[differ])
        hi = np.maximum(pa[differ], pb[differ])
        parent[hi] = lo  # hi is a root (paths are compressed); conflicting writes: any wins
        while True:
            pp = parent[parent]
            if np.array_equal(pp, parent):
                break
            parent = pp
    return int(len(np.unique(parent[tris.ravel()])))


def analyse(verts: np.ndarray, tris: np.ndarray) -> dict:
    """Counts, components (raw and after welding equal positions), topology, area."""
    verts = np.ascontiguousarray(verts, dtype=np.float64)
    tris = np.ascontiguousarray(tris, dtype=np.int64)
    nv, nt = len(verts), len(tris)
    p0, p1, p2 = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    cross = np.cross(p1 - p0, p2 - p0)
    tri_area = 0.5 * np.sqrt(np.einsum("ij,ij->i", cross, cross))
    repeated = (tris[:, 0] == tris[:, 1]) | (tris[:, 1] == tris[:, 2]) | (tris[:, 0] == tris[:, 2])
    # Weld: vertices with bitwise-equal float32 positions become one.
    v32 = np.ascontiguousarray(verts.astype(np.float32)).view(np.uint32).astype(np.uint64)
    key1 = (v32[:, 0] << np.uint64(32)) | v32[:, 1]
    order = np.lexsort((v32[:, 2], key1))
    ks1, ks2 = key1[order], v32[order, 2]
    new = np.ones(nv, dtype=bool)
    new[1:] = (ks1[1:] != ks1[:-1]) | (ks2[1:] != ks2[:-1])
    weld = np.empty(nv, dtype=np.int64)
    weld[order] = np.cumsum(new) - 1
    distinct = int(new.sum())
    wt = weld[tris]
    # Edges (undirected, of the welded mesh) and how many triangles use each.
    e = np.concatenate([wt[:, [0, 1]], wt[:, [1, 2]], wt[:, [2, 0]]])
    e.sort(axis=1)
    ekey = e[:, 0] * distinct + e[:, 1]
    _, uses = np.unique(ekey, return_counts=True)
    used_v = len(np.unique(wt.ravel()))
    return {
        "triangles": nt,
        "vertices": nv,
        "distinct_positions": distinct,
        "components": union_find_components(nv, tris),
        "components_welded": union_find_components(distinct, wt),
        "euler_welded": int(used_v - len(uses) + nt),
        "boundary_edges_welded": int((uses == 1).sum()),
        "nonmanifold_edges_welded": int((uses > 2).sum()),
        "degenerate_triangles": int((repeated | (tri_area == 0.0)).sum()),
        "area": float(tri_area.sum()),
    }


def lattice_offset(verts: np.ndarray, h: float) -> float:
    """Largest distance, in cells, from a vertex's second-nearest-to-lattice coordinate to the
    lattice i·h (0 when every vertex lies on a lattice edge, up to f32 rounding)."""
    g = verts.astype(np.float64) / h
    d = np.sort(np.abs(g - np.rint(g)), axis=1)
    return float(d[:, 1].max()) if len(d) else 0.0


# ---------------------------------------------------------------------------------------------
# Peers
# ---------------------------------------------------------------------------------------------


def summary(walls, cpus) -> dict:
    """Median wall and CPU time of a tool's rounds, and every round's wall time."""
    return {"median_s": float(np.median(walls)), "times_s": walls, "cpu_median_s": float(np.median(cpus))}


def run_skimage(vol, h):
    from skimage.measure import marching_cubes

    return marching_cubes(vol, level=MAGIC, spacing=(h, h, h))


class VtkFE:
    """vtkFlyingEdges3D on a vtkImageData wrapping `vol` (indexed [k, j, i], x fastest, as VTK)."""

    def __init__(self, vol, h):
        from vtkmodules.util.numpy_support import numpy_to_vtk
        from vtkmodules.vtkCommonDataModel import vtkImageData
        from vtkmodules.vtkFiltersCore import vtkFlyingEdges3D

        nk, nj, ni = vol.shape
        self.vol = vol  # keep alive: the VTK array borrows its memory
        img = vtkImageData()
        img.SetDimensions(ni, nj, nk)
        img.SetSpacing(h, h, h)
        img.SetOrigin(0.0, 0.0, 0.0)
        arr = numpy_to_vtk(vol.reshape(-1), deep=False)
        arr.SetName("F")
        img.GetPointData().SetScalars(arr)
        self.arr, self.img = arr, img
        fe = vtkFlyingEdges3D()
        fe.SetInputData(img)
        fe.SetValue(0, MAGIC)
        fe.ComputeNormalsOn()
        fe.ComputeGradientsOff()
        fe.ComputeScalarsOff()
        self.fe = fe

    def update(self):
        self.fe.Modified()
        self.fe.Update()
        return self.fe.GetOutput()

    @staticmethod
    def mesh(poly):
        from vtkmodules.util.numpy_support import vtk_to_numpy

        verts = vtk_to_numpy(poly.GetPoints().GetData())
        polys = poly.GetPolys()
        conn = vtk_to_numpy(polys.GetConnectivityArray())
        offs = vtk_to_numpy(polys.GetOffsetsArray())
        if not np.all(np.diff(offs) == 3):
            raise RuntimeError("VTK output has non-triangle polygons")
        has_normals = poly.GetPointData().GetNormals() is not None
        return verts, conn.reshape(-1, 3), has_normals


def vtk_backend(threads: int):
    from vtkmodules.vtkCommonCore import vtkSMPTools

    vtkSMPTools.SetBackend("Sequential" if threads == 1 else "STDThread")
    vtkSMPTools.Initialize(threads)
    return vtkSMPTools.GetBackend(), vtkSMPTools.GetEstimatedNumberOfThreads()


def run_mcubes(vol):
    import mcubes

    return mcubes.marching_cubes(vol, MAGIC)


def peer_versions() -> dict:
    import mcubes  # noqa: F401
    import skimage
    from vtkmodules.vtkCommonCore import vtkVersion

    try:
        from importlib.metadata import version

        pm = version("PyMCubes")
    except Exception:  # pragma: no cover
        pm = "?"
    import inspect

    from skimage.measure import marching_cubes

    method = inspect.signature(marching_cubes).parameters["method"].default
    return {
        "skimage": skimage.__version__,
        "skimage_default_method": method,
        "vtk": vtkVersion.GetVTKVersion(),
        "pymcubes": pm,
    }


# ---------------------------------------------------------------------------------------------
# Driver
# ---------------------------------------------------------------------------------------------


def run_rust(scene_path, res, threads, dump=None):
    """One timed softex run (after a warm-up run in the same process), as `mesh-bench` JSON."""
    cmd = [str(BIN), "--scene", str(scene_path), "--res", str(res)]
    cmd += ["--threads", str(threads), "--reps", "1", "--warmup", "1"]
    if dump:
        cmd += ["--dump-mesh", str(dump)]
    res = subprocess.run(cmd, check=True, capture_output=True, text=True)
    return json.loads(res.stdout)


def merge_rust(runs: list[dict]) -> dict:
    """The rounds of one softex configuration as one record: the last run's mesh checks and
    stats, with medians over the rounds for the times."""
    out = dict(runs[-1])
    walls = [r["median_s"] for r in runs]
    out["median_s"] = float(np.median(walls))
    out["times_s"] = walls
    out["polygonize_median_s"] = float(np.median([r["polygonize_median_s"] for r in runs]))
    out["cpu_median_s"] = float(np.median([r["cpu_median_s"] for r in runs]))
    out["triangles_per_s"] = out["stats"]["triangles"] / out["median_s"]
    out["reps"] = len(runs)
    out["hashes"] = sorted({r["mesh_hash"] for r in runs})
    return out


def load_dump(prefix: Path):
    pos = np.fromfile(f"{prefix}.pos.f32", dtype="<f4").reshape(-1, 3)
    tri = np.fromfile(f"{prefix}.tri.u32", dtype="<u4").reshape(-1, 3)
    for suffix in ("pos.f32", "tri.u32"):
        Path(f"{prefix}.{suffix}").unlink()
    return pos, tri


def ms(s: float) -> str:
    return f"{s * 1e3:,.1f}" if s < 10 else f"{s * 1e3:,.0f}"


def mrate(r: float) -> str:
    return f"{r / 1e6:.1f} M/s"


def components_cell(x: dict) -> str:
    """Components, and in parentheses the count after welding where that differs."""
    welded = x["components_welded"]
    return str(x["components"]) + (f" ({welded})" if welded != x["components"] else "")


TOOLS = ["softex", "skimage", "vtk", "mcubes"]
TOOL_NAMES = {"softex": "softex", "skimage": "skimage", "vtk": "VTK FE", "mcubes": "PyMCubes"}


def main() -> int:
    if not BIN.exists():
        sys.exit(f"missing {BIN}: build it with `cargo build --release -p softex-bench`")
    OUT.mkdir(exist_ok=True)
    run = Run(**peer_versions())
    rows, results, failures = [], [], []
    for name, label, centers, radius, toml in scene_list():
        scene_path = OUT / f"mesh-{name}.toml"
        scene_path.write_text(toml)
        for cells in CELLS:
            row, result, fails = bench_lattice(name, label, centers, radius, scene_path, cells)
            rows.append(row)
            results.append(result)
            failures += fails
            print(f"{name} @ 1/{cells} done ({run.elapsed():.0f} s)", file=sys.stderr)

    run.finish()
    report.save_results(OUT / "mesh-results.json", run, results=results)
    table = "\n".join(
        [
            "| scene | cell | softex 1 thread | softex 2 threads | numpy field | skimage, e2e "
            "| VTK FE 1 / 2 thr | PyMCubes, e2e | skimage / softex | VTK / softex "
            "| triangles: softex / skimage / VTK / PyMCubes | components (same order) | target met? |",
            "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
            *rows,
        ]
    )
    report.conclude(run, table, failures)
    # Written even when a cross-check failed (the failures are listed in the section), so that
    # the figures of a polygonizer still being worked on are on record; the exit status says so.
    path = report.write_section(
        "Polygonizer",
        section(table, run, results, failures),
        "bench/run-mesh.sh",
        "about 2 minutes on 2 cores, after the first build and peer install",
    )
    report.wrote(path, run)
    return 1 if failures else 0


def bench_lattice(name, label, centers, radius, scene_path, cells):
    """One scene at one lattice: every tool's rounds, the meshes' analysis and the
    cross-checks: (the table row, the raw record, failed checks)."""
    radii = np.full(len(centers), radius)
    failures = []
    n = cells + 1
    h = 1.0 / cells
    tag = f"{name} @ 1/{cells}"
    vol = np.empty((n, n, n))
    numpy_grid(centers, radii, n, vol)
    vtk_fe = VtkFE(vol, h)  # wraps `vol`, which every round's field refills in place
    prefix = OUT / f"mesh-{name}-{cells}"
    # The peers' steps, in round order; the first round is an untimed warm-up of each.
    steps = [
        ("field", lambda: numpy_grid(centers, radii, n, vol)),
        ("skimage", lambda: run_skimage(vol, h)),
        ("vtk1", vtk_fe.update),
        ("vtk2", vtk_fe.update),
        ("mcubes", lambda: run_mcubes(vol)),
    ]
    walls = {k: [] for k, _ in steps}
    cpus = {k: [] for k, _ in steps}
    outputs, backends = {}, {}
    rust_runs = {t: [] for t in THREADS}
    for rnd in range(ROUNDS + 1):
        for key, fn in steps:
            if key.startswith("vtk"):
                backends[int(key[3:])] = vtk_backend(int(key[3:]))
            outputs[key], wall, cpu = timed_once(fn)
            if rnd > 0:
                walls[key].append(wall)
                cpus[key].append(cpu)
        if rnd > 0:
            for t in THREADS:
                dump = prefix if (t == 1 and rnd == 1) else None
                rust_runs[t].append(run_rust(scene_path, n, t, dump))
    timing = {k: summary(walls[k], cpus[k]) for k in walls}
    field_s, field_all, field_cpu = (timing["field"][x] for x in ("median_s", "times_s", "cpu_median_s"))
    sk_s, sk_all, sk_cpu = (timing["skimage"][x] for x in ("median_s", "times_s", "cpu_median_s"))
    mc_s, mc_all, mc_cpu = (timing["mcubes"][x] for x in ("median_s", "times_s", "cpu_median_s"))
    vtk_runs = {t: {**timing[f"vtk{t}"], "backend": backends[t]} for t in THREADS}
    sk_verts, sk_faces, sk_normals, _ = outputs["skimage"]
    vtk_verts, vtk_tris, vtk_normals = VtkFE.mesh(vtk_fe.fe.GetOutput())
    mc_verts, mc_tris = mc = outputs["mcubes"]
    sk = outputs["skimage"]
    outputs.clear()
    rust = {t: merge_rust(rust_runs[t]) for t in THREADS}
    sx_verts, sx_tris = load_dump(prefix)
    # Per-round ratios (each round's tools ran back to back): their medians are the
    # reported ratios, less sensitive to drift than ratios of medians.
    per_round_sk = [
        (walls["field"][i] + walls["skimage"][i]) / rust_runs[2][i]["median_s"] for i in range(ROUNDS)
    ]
    per_round_vtk = [walls["vtk2"][i] / rust_runs[2][i]["median_s"] for i in range(ROUNDS)]

    an = {
        "softex": analyse(sx_verts, sx_tris),
        "skimage": analyse(sk_verts, sk_faces),
        "vtk": analyse(vtk_verts, vtk_tris),
        "mcubes": analyse(mc_verts * h, mc_tris),
    }
    del sk, sk_verts, sk_faces, sk_normals, vtk_verts, vtk_tris, mc, mc_verts, mc_tris
    r1, r2 = rust[1], rust[2]
    off = lattice_offset(sx_verts, h)
    del sx_verts, sx_tris

    # Cross-checks.
    st = r1["stats"]
    if r1["hashes"] != r2["hashes"] or len(r1["hashes"]) != 1:
        failures.append(f"{tag}: softex mesh differs between runs or thread counts")
    if an["softex"]["components"] != st["components"] or an["softex"]["triangles"] != st["triangles"]:
        failures.append(f"{tag}: union-find/stat mismatch {an['softex']} vs {st}")
    if r1["max_distance_to_surface_cells"] > DISTANCE_TOL:
        w = r1["worst_vertex"]
        failures.append(
            f"{tag}: softex vertex {w['position']} is "
            f"{r1['max_distance_to_surface_cells']:.2e} cells "
            f"off F = 0.5 (F = {w['f']:.6f}, |grad F| = {w['gradient_norm']:.3g}); "
            f"max |F(v) - 0.5| = {r1['max_abs_f_minus_magic']:.2e}"
        )
    if off > LATTICE_TOL:
        failures.append(f"{tag}: softex vertices off the peers' lattice by {off:.2e} cells")
    if not (r1["has_normals"] and r1["has_fhc"]):
        failures.append(f"{tag}: softex mesh lacks normals or <f,h,c>")
    if not vtk_normals:
        failures.append(f"{tag}: VTK output has no normals")
    ref_t, ref_a = an["softex"]["triangles"], an["softex"]["area"]
    for tool in TOOLS[1:]:
        ratio = an[tool]["triangles"] / max(ref_t, 1)
        if not (1 / TRI_FACTOR <= ratio <= TRI_FACTOR):
            failures.append(f"{tag}: {tool} has {an[tool]['triangles']} triangles vs softex {ref_t}")
        da = abs(an[tool]["area"] / ref_a - 1.0)
        if da > AREA_TOL:
            failures.append(f"{tag}: {tool} area {an[tool]['area']:.5f} vs softex {ref_a:.5f}")
    if abs(r1["area"] / ref_a - 1) > 1e-9:
        failures.append(f"{tag}: softex area from Rust {r1['area']} vs python {ref_a}")

    s1, s2 = r1["median_s"], r2["median_s"]
    sk_e2e, mc_e2e = field_s + sk_s, field_s + mc_s
    v1, v2 = vtk_runs[1]["median_s"], vtk_runs[2]["median_s"]
    rate1, rate2 = r1["triangles_per_s"], r2["triangles_per_s"]
    ratio_sk, ratio_vtk = float(np.median(per_round_sk)), float(np.median(per_round_vtk))
    misses = [
        x
        for x, ok in (
            ("< 10× skimage", ratio_sk >= TARGET_SKIMAGE),
            ("slower than VTK", ratio_vtk > 1.0),
            ("< 20 M tri/s/core", rate1 >= TARGET_RATE),
        )
        if not ok
    ]
    met = "yes" if not misses else "no (" + ", ".join(misses) + ")"
    tris = " / ".join(f"{an[t]['triangles']:,}" for t in TOOLS)
    comps = " / ".join(components_cell(an[t]) for t in TOOLS)
    row = (
        f"| {label} | 1/{cells} | {ms(s1)} ({mrate(rate1)}) | {ms(s2)} ({mrate(rate2 / 2)}/thr) "
        f"| {ms(field_s)} | {ms(sk_e2e)} | {ms(v1)} / {ms(v2)} | {ms(mc_e2e)} "
        f"| {ratio_sk:.1f}× | {ratio_vtk:.2f}× | {tris} | {comps} | {met} |"
    )
    result = {
        "scene": name,
        "label": label,
        "keys": len(centers),
        "radius": radius,
        "cells": cells,
        "lattice_points": n,
        "softex": {str(t): rust[t] for t in THREADS},
        "numpy_field": {"median_s": field_s, "times_s": field_all, "cpu_median_s": field_cpu},
        "skimage": {
            "median_s": sk_s,
            "times_s": sk_all,
            "cpu_median_s": sk_cpu,
            "end_to_end_s": sk_e2e,
        },
        "vtk": {str(t): vtk_runs[t] for t in THREADS},
        "mcubes": {
            "median_s": mc_s,
            "times_s": mc_all,
            "cpu_median_s": mc_cpu,
            "end_to_end_s": mc_e2e,
        },
        "analysis": an,
        "per_round_ratio_skimage": per_round_sk,
        "per_round_ratio_vtk": per_round_vtk,
        "softex_lattice_offset_cells": off,
    }
    return row, result, failures


def section(table, run, results, failures) -> str:
    facts, total_s = run.facts, run.total_s
    notes = []
    for r in results:
        a = r["analysis"]
        sx = r["softex"]["1"]
        st = sx["stats"]

        def diff(tool):
            d = a[tool]["triangles"] - a["softex"]["triangles"]
            return f"{d:+,} ({100 * d / a['softex']['triangles']:+.2f} %)"

        def rel_area(tool):
            return f"{a[tool]['area'] / a['softex']['area'] - 1:+.2%}"

        def share(x):
            return f"{100 * x['cpu_median_s'] / x['median_s']:.0f} %"

        def topo(tool):
            x = a[tool]
            s = f"χ = {x['euler_welded']}"
            if x["boundary_edges_welded"]:
                s += f", {x['boundary_edges_welded']:,} boundary edges"
            if x["nonmanifold_edges_welded"]:
                s += f", {x['nonmanifold_edges_welded']:,} edges in > 2 triangles"
            if x["distinct_positions"] != x["vertices"]:
                s += f", {x['vertices'] - x['distinct_positions']:,} duplicate vertices"
            if x["degenerate_triangles"]:
                s += f", {x['degenerate_triangles']:,} degenerate triangles"
            return s

        notes.append(
            f"  - {r['label']}, 1/{r['cells']}: softex {st['vertices']:,} vertices, {topo('softex')}; "
            f"skimage {a['skimage']['vertices']:,} vertices, {diff('skimage')} triangles, {topo('skimage')}; "
            f"VTK {a['vtk']['vertices']:,}, {diff('vtk')}, {topo('vtk')}; "
            f"PyMCubes {a['mcubes']['vertices']:,}, {diff('mcubes')}, {topo('mcubes')}. "
            f"Area: softex {a['softex']['area']:.5f}, skimage {rel_area('skimage')}, "
            f"VTK {rel_area('vtk')}, PyMCubes {rel_area('mcubes')}. "
            f"softex max |F(v) − 0.5| = {sx['max_abs_f_minus_magic']:.1e} "
            f"(≤ {sx['max_distance_to_surface_cells']:.1e} cells off the surface); "
            f"{st['bricks']} bricks, {st['corner_evaluations'] / 1e6:.2f} M corner and "
            f"{st['vertex_evaluations'] / 1e6:.2f} M vertex evaluations; polygonize alone "
            f"{sx['polygonize_median_s'] * 1e3:.1f} ms of {sx['median_s'] * 1e3:.1f} ms. "
            f"CPU time / wall time (median): softex {share(sx)} (1 thread), "
            f"{share(r['softex']['2'])} (2 threads, of 200 %), numpy field {share(r['numpy_field'])}, "
            f"skimage {share(r['skimage'])}, VTK {share(r['vtk']['1'])} / {share(r['vtk']['2'])}, "
            f"PyMCubes {share(r['mcubes'])}."
        )
    failed = (
        "- **Cross-checks that FAILED in this run** (the script exited with status 1):\n"
        + "".join(f"  - {f}\n" for f in failures)
        if failures
        else ""
    )
    disturbed = (
        f"**Disturbed run:** other processes used {100 * facts['busy_frac']:.0f}% of the machine's CPU time "
        "while it ran, so these figures (the 2-thread ones above all) understate every tool; "
        "rerun `bench/run-mesh.sh` on a quiet machine.\n\n"
        if run.disturbed
        else ""
    )
    return f"""## Polygonizer

`bench/run-mesh.sh` (driver `bench/mesh.py`, Rust side `bench/src/bin/mesh-bench.rs`).

- Scenes: the field benchmark's three random scenes (20, 200 and 2000 keys, R = 0.2, 0.1,
  0.05; drawn as in `bench/field.py`) and a 20-key helix: key i (t = i/19) at
  (0.5 + 0.25 cos 4πt, 0.5 + 0.25 sin 4πt, 0.25 + 0.5 t), two turns of radius 0.25 and pitch
  0.25, R = {scenes.HELIX_R} (neighbours 0.164 apart merge into one tube; the turns stay apart).
  Wyvill kernel, strength 1, magic 0.5; written to `bench/out/mesh-*.toml`.
- Lattice: cell 1/128 and 1/256, i.e. N = 129 and 257 points per axis over the unit cube at
  i/(N − 1). The peers get the whole N³ volume; softex gets `cell = 1/(N − 1)` and, as
  `bounds`, the lattice-aligned box holding the field's support (softex centres its lattice
  in the clip box), so its lattice corners are the peers' points (checked: every softex vertex
  lies on a lattice edge of it) and its extra clip-box corners have F = 0 like the peers' extra
  points: the same crossed edges.
- softex, end to end (keys in; indexed mesh with positions, analytic normals and `<f,h,c>`
  out): `Model::field` + `polygonize` (default options: complete search on) into a reused
  `Mesh`, in a rayon pool of 1 or 2 threads, each timed run after a warm-up run in the same
  process.
  Triangles/s: per thread for the 2-thread run.
- Rounds: after an untimed warm-up round, {ROUNDS} timed rounds, each running every tool once,
  back to back (numpy field, skimage, VTK with 1 and 2 threads, PyMCubes, softex with 1 and 2
  threads). Times are medians over the rounds; the ratio columns are the medians of each
  round's own ratio (a shared VM drifts by up to 1.6× within a run, and tools timed minutes
  apart would carry that into their ratio).
- Peers, in the driver's process; versions
  scikit-image {facts['skimage']}, VTK {facts['vtk']}, PyMCubes {facts['pymcubes']} (pinned in
  `bench/run-mesh.sh`):
  - numpy field: the field benchmark's splatting (`numpy_grid` in
    `bench/softexbench/numpy_field.py`, float64, one thread) over the N³ lattice; included in
    the skimage and PyMCubes end-to-end times;
  - scikit-image `measure.marching_cubes(vol, level=0.5, spacing=(h, h, h))`, method
    `"{facts['skimage_default_method']}"` (the default in this version, read from its
    signature); it converts the volume to float32 inside the call; outputs vertices, faces,
    gradient normals and values;
  - VTK `vtkFlyingEdges3D` on a `vtkImageData` wrapping the volume (no copy), normals on
    (scalars and gradients off); `Update()` alone, i.e. extraction without the field, as the
    issue says; SMP backend "Sequential" (1 thread, the wheel's default) and "STDThread"
    with 2 threads; outputs points, triangles and gradient normals;
  - PyMCubes `mcubes.marching_cubes(vol, 0.5)`: vertices and triangles only (no normals).
  No peer outputs texture coordinates, let alone `<f,h,c>`.
- Targets (issue), softex with 2 threads: ≥ 10× numpy + skimage end to end (column
  skimage / softex); faster than VTK Flying Edges' extraction alone, both at 2 threads
  (column VTK / softex > 1); ≥ 20 M triangles/s per core (the 1-thread run).
- Cross-checks (the script fails if any is broken): triangle counts of every peer within a
  factor {TRI_FACTOR} of softex's; surface areas within {AREA_TOL:.0%}; every softex vertex within
  {DISTANCE_TOL:g} cell of F = 0.5 (first order: |F(v) − 0.5| / |∇F(v)|, f64 field at the f32
  positions); softex vertices on the
  peers' lattice; 1 and 2 threads give the same mesh (hash); the driver's union-find agrees
  with `PolygonizeStats::components`. Components: union-find over triangle vertex indices
  (vectorised numpy, `bench/mesh.py`); in parentheses where welding bitwise-equal positions
  changes it. χ = V − E + F of the welded mesh (2 per sphere-like component).
- Why triangle counts differ: every tool puts one vertex on each lattice edge whose ends
  straddle 0.5 (so the vertex counts agree wherever no tool adds a vertex of its own), and a
  closed 2-manifold has F = 2V − 2χ, so the triangle counts can differ only through the
  ambiguous cases. softex separates the corners above the level on an ambiguous face, and so
  does VTK's case table (its meshes have softex's counts, components and χ); PyMCubes always
  joins them; scikit-image's Lewiner decides with the asymptotic decider on the trilinear
  interpolant and adds a vertex inside the cell for some interior ambiguities (extra
  vertices below). Checked on a 4³ volume holding two inside corners diagonal on a face, at
  level 0.4 and 0.6: softex's rule and VTK give two components, PyMCubes one at both levels,
  scikit-image one at 0.4 and two at 0.6. The peers interpolate linearly and put a vertex at
  a lattice corner when the corner's value is within rounding of 0.5, so two edges' vertices
  can coincide (in float32): duplicate positions and degenerate triangles below, and, after
  welding, edges in more than two triangles. softex keeps every vertex at least three float32
  ulps from the corners, so it has neither.
{chr(10).join(notes)}
{failed}- Machine: {facts['cpu']}, `nproc` = {facts['nproc']}; {facts['rustc']}; Python
  {facts['python']}, numpy {facts['numpy']}. Run on {facts['date']}, {total_s:.0f} s in all;
  1-minute load average {facts['loadavg']} at the start, and other processes used
  {facts['other_cpu_s']:.1f} CPU-s of the {facts['available_cpu_s']:.0f} available during the run.
  The CPU-time shares in the notes above (CPU time of the timed threads over wall time) show how much of each
  measurement the tool actually ran: below 100 % (200 % for two threads) it waited for a core.

{disturbed}Times in ms (triangles/s in parentheses); "e2e" includes the numpy field.

{table}
"""


if __name__ == "__main__":
    sys.exit(main())
