"""Shared code of the benchmark drivers in bench/ (field.py, mesh.py, render.py, raytrace.py).

Modules, one concept each:
  env         where things are (repository, bench/out, BENCHMARKS.md, release binaries) and the
              run's knobs (smoke mode, repetition counts);
  scenes      the random key sets (20, 200, 2000 keys), the helix, the Wyvill scene files;
  numpy_field the numpy peer of the field evaluation (lattice splatting, point queries);
  view        the renderer benchmarks' shared look and their softex / POV-Ray twin scene files;
  machine     machine facts and CPU-time accounting (was anything else running?);
  timing      timing helpers (warm-up + median, timed child processes, alternating pairs);
  runners     running `softex render --summary json` and POV-Ray;
  images      reading renders back and comparing coverage (IoU, centroid, edge error);
  report      BENCHMARKS.md: one function rewrites a benchmark's section and how-to-run row.

The drivers are scripts run from bench/ (their folder is on sys.path), so they import this
package as `softexbench`.
"""
