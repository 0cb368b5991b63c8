"""Write the short generated fluid sequence of examples/particles/swirl.toml: 3000 particles of
a round blob that swirls (differential rotation about the vertical axis: the middle turns
faster than the rim) and sways, as binary PLY files with an `id` per particle,
frames/fluid_0000.ply to fluid_0023.ply (beside this script, or in the folder given).
Deterministic, plain Python (no numpy), and byte for byte what `softex gallery` generates in
memory for its `particles` entry (crates/softex-cli/src/fluid.rs, which says how).

    python3 examples/particles/make-fluid.py      # then: softex animate examples/particles/swirl.toml -o swirl.mp4
"""
import math
import struct
import sys
from pathlib import Path

N, FRAMES, SEED = 3000, 24, 1987
M64 = (1 << 64) - 1


def splitmix(state):
    """SplitMix64: (next state, 64 random bits)."""
    state = (state + 0x9E3779B97F4A7C15) & M64
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M64
    return state, z ^ (z >> 31)


def rest_positions():
    state, rest = SEED, []
    while len(rest) < N:
        p = []
        for _ in range(3):
            state, bits = splitmix(state)
            p.append(-1.0 + 2.0 * ((bits >> 11) / float(1 << 53)))
        x, y, z = p
        if x * x + (y / 0.7) * (y / 0.7) + z * z < 1.0:
            rest.append((x, y, z))
    return rest


def frame_ply(rest, k):
    s = k / FRAMES
    sway = 0.25 * math.sin(2.0 * math.pi * s)
    header = (
        f"ply\nformat binary_little_endian 1.0\nelement vertex {N}\nproperty float x\nproperty float y\n"
        "property float z\nproperty int id\nend_header\n"
    )
    body = bytearray()
    for i, (x, y, z) in enumerate(rest):
        a = 2.2 * s / (1.0 + 3.0 * (x * x + z * z))  # the middle turns faster: the texture shears
        c, sn = math.cos(a), math.sin(a)
        body += struct.pack("<fffi", c * x - sn * z + sway * y, y, sn * x + c * z, i)
    return header.encode() + bytes(body)


def main():
    out = (Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent) / "frames"
    out.mkdir(parents=True, exist_ok=True)
    rest = rest_positions()
    for k in range(FRAMES):
        (out / f"fluid_{k:04d}.ply").write_bytes(frame_ply(rest, k))
    print(f"wrote {FRAMES} frames of {N} particles to {out}")


if __name__ == "__main__":
    main()
