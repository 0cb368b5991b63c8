"""Write a short generated fluid sequence for examples/particles/swirl.toml: 3000 particles
of a round blob that swirls (differential rotation about the vertical axis: the middle turns
faster than the rim) and sways, as ASCII PLY files with `id`s, frames/fluid_0000.ply to
fluid_0023.ply. Deterministic; plain Python (no numpy).

    python3 examples/particles/make-fluid.py      # then: softex animate examples/particles/swirl.toml -o swirl.gif
"""
import math
import random
from pathlib import Path

N, FRAMES = 3000, 24
out = Path(__file__).parent / "frames"
out.mkdir(exist_ok=True)
rnd = random.Random(1987)
rest = []
while len(rest) < N:
    p = (rnd.uniform(-1, 1), rnd.uniform(-1, 1), rnd.uniform(-1, 1))
    if p[0] ** 2 + (p[1] / 0.7) ** 2 + p[2] ** 2 < 1.0:
        rest.append(p)
for k in range(FRAMES):
    s = k / FRAMES
    lines = []
    for i, (x, y, z) in enumerate(rest):
        r = math.hypot(x, z)
        a = 2.2 * s / (1.0 + 3.0 * r * r)  # the middle turns faster: the texture shears
        c, sn = math.cos(a), math.sin(a)
        sway = 0.25 * math.sin(2 * math.pi * s) * y
        lines.append(f"{c * x - sn * z + sway:.6f} {y:.6f} {sn * x + c * z:.6f} {i}")
    header = f"ply\nformat ascii 1.0\nelement vertex {N}\nproperty float x\nproperty float y\nproperty float z\nproperty int id\nend_header\n"
    (out / f"fluid_{k:04d}.ply").write_text(header + "\n".join(lines) + "\n")
print(f"wrote {FRAMES} frames of {N} particles to {out}")
