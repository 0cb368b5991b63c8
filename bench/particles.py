"""softex mesh vs splashsurf on generated particle sets (run by bench/run-particles.sh).

Sets: `slab`, N particles uniform in a 1 × 0.3 × 1 box; `splash`, 80 % of them uniform in a
1 × 0.2 × 1 pool and 20 % a spray above it (uniform in a 0.4 × 0.5 × 0.4 column, sparse). The
support radius is R = 2.5 × the pool's mean spacing (about 65 particles overlap each point of
the pool). Both programs read the same splashsurf `.xyz` file (little-endian f32 x y z) and
write a binary PLY with normals (softex also with <f,h,c>), at the same support radius and cube
size: softex `[[particles]] radius = R` and its default cell R/8; splashsurf
`-r R/5 -l 2.5 -c 0.625` (particle radius R/5, compact support 2 · 2.5 · R/5 = R, cubes of
0.625 · R/5 = R/8), its default iso-value and no post-processing. Timed: wall time of the
whole process, file in to file out, and peak memory (/usr/bin/time -v), one run each.
"""
import argparse
import json
import os
import random
import re
import struct
import subprocess
import sys
from array import array
from pathlib import Path


def generate(kind, n, path):
    rnd = random.Random(17 + n)
    if kind == "slab":
        vol = 1.0 * 0.3 * 1.0
        pts = [(rnd.random(), 0.3 * rnd.random(), rnd.random()) for _ in range(n)]
        spacing = (vol / n) ** (1 / 3)
    else:
        pool = int(0.8 * n)
        spacing = (1.0 * 0.2 * 1.0 / pool) ** (1 / 3)
        pts = [(rnd.random(), 0.2 * rnd.random(), rnd.random()) for _ in range(pool)]
        pts += [(0.3 + 0.4 * rnd.random(), 0.2 + 0.5 * rnd.random(), 0.3 + 0.4 * rnd.random()) for _ in range(n - pool)]
    a = array("f", [c for p in pts for c in p])
    if sys.byteorder != "little":
        a.byteswap()
    with open(path, "wb") as f:
        a.tofile(f)
    return 2.5 * spacing


def timed(cmd):
    r = subprocess.run(["/usr/bin/time", "-v"] + cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{cmd[0]} failed:\n{r.stdout}\n{r.stderr}")
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", r.stderr).group(1)
    secs = sum(float(x) * 60 ** i for i, x in enumerate(reversed(wall.split(":"))))
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", r.stderr).group(1))
    return secs, rss * 1024


def ply_faces(path):
    with open(path, "rb") as f:
        head = f.read(4096).split(b"end_header")[0].decode("latin-1")
    m = re.search(r"element face (\d+)", head)
    return int(m.group(1)) if m else 0


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--softex", required=True)
    ap.add_argument("--splashsurf", required=True)
    ap.add_argument("--sizes", default=os.environ.get("BENCH_SIZES", "10000 100000"))
    ap.add_argument("--out", default=str(Path(__file__).parent / "out"))
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for kind in ["slab", "splash"]:
        for n in [int(s) for s in a.sizes.split()]:
            xyz = out / f"{kind}-{n}.xyz"
            r = generate(kind, n, xyz)
            scene = out / f"{kind}-{n}.toml"
            scene.write_text(f'[[particles]]\nfile = "{xyz.name}"\nradius = {r!r}\n')
            s_out = out / f"{kind}-{n}-softex.ply"
            p_out = out / f"{kind}-{n}-splashsurf.ply"
            st, sm = timed([a.softex, "mesh", str(scene), "-o", str(s_out)])
            pr = r / 5
            pt, pm = timed([a.splashsurf, "reconstruct", str(xyz), "-o", str(p_out), "-r", repr(pr), "-l", "2.5",
                            "-c", "0.625", "--normals=on", "--num-threads", "2"])
            row = dict(set=kind, particles=n, R=r, softex_s=st, softex_bytes=sm, softex_triangles=ply_faces(s_out),
                       splashsurf_s=pt, splashsurf_bytes=pm, splashsurf_triangles=ply_faces(p_out))
            rows.append(row)
            print(json.dumps(row), flush=True)
    lines = ["| set | particles | softex s | splashsurf s | ratio (splashsurf / softex) | softex MB | splashsurf MB | softex triangles | splashsurf triangles | softex s per 1000 triangles |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for w in rows:
        lines.append(f"| {w['set']} | {w['particles']:,} | {w['softex_s']:.2f} | {w['splashsurf_s']:.2f} | "
                     f"{w['splashsurf_s'] / w['softex_s']:.2f} | {w['softex_bytes'] / 1e6:.0f} | {w['splashsurf_bytes'] / 1e6:.0f} | "
                     f"{w['softex_triangles']:,} | {w['splashsurf_triangles']:,} | {1000 * w['softex_s'] / max(w['softex_triangles'], 1):.4f} |")
    table = "\n".join(lines)
    (out / "particles.md").write_text(table + "\n")
    (out / "particles.json").write_text(json.dumps(rows, indent=1))
    print(table)


if __name__ == "__main__":
    main()
