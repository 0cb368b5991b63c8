"""The benchmark scenes: the random key sets (20, 200 and 2000 keys), the helix, and the Wyvill
scene files (TOML) of the field and polygonizer benchmarks."""

from __future__ import annotations

import math

import numpy as np

# (keys, radius R) of the random scenes; positions uniform in [0.2, 0.8]^3.
SCENES = [(20, 0.2), (200, 0.1), (2000, 0.05)]
MAGIC = 0.5

HELIX_KEYS, HELIX_R = 20, 0.15


def random_keys(nkeys: int) -> tuple[np.ndarray, np.random.Generator]:
    """The scene's key positions (draw 1 of a fresh `np.random.default_rng(1)`, key 0's x, y, z,
    then key 1's, ...: the 20-key scene's keys are the first 20 of the 200-key scene's), and the
    generator after that draw, for a benchmark's further draws."""
    rng = np.random.default_rng(1)
    return rng.uniform(0.2, 0.8, size=(nkeys, 3)), rng


def keys_for(nkeys: int) -> np.ndarray:
    """The random scene's key positions (`random_keys`)."""
    return random_keys(nkeys)[0]


def random_note(nkeys: int, radius: float) -> str:
    """The comment that opens a random scene's file."""
    return (
        f"{nkeys} random keys: positions uniform in [0.2, 0.8]^3 "
        f"(numpy default_rng(1)), R = {radius!r}."
    )


def helix_positions() -> np.ndarray:
    """Key i (t = i/19) at (0.5 + 0.25 cos 4πt, 0.5 + 0.25 sin 4πt, 0.25 + 0.5 t)."""
    t = np.arange(HELIX_KEYS) / (HELIX_KEYS - 1)
    a = 4.0 * math.pi * t
    return np.stack([0.5 + 0.25 * np.cos(a), 0.5 + 0.25 * np.sin(a), 0.25 + 0.5 * t], axis=1)


def helix_note() -> str:
    """The comment that opens the helix scene's file."""
    return (
        f"{HELIX_KEYS}-key helix: key i at (0.5 + 0.25 cos 4πt, 0.5 + 0.25 sin 4πt, 0.25 + 0.5 t), "
        f"t = i/{HELIX_KEYS - 1}; R = {HELIX_R!r}."
    )


def wyvill_toml(positions: np.ndarray, radius: float, note: str) -> str:
    """A softex scene file: Wyvill kernel, magic 0.5, one key of radius `radius` (strength 1)
    at each position, opening with the comment `note`."""
    lines = [f"# {note}", f"magic = {MAGIC}", 'kernel = "wyvill"', ""]
    for x, y, z in positions.tolist():
        # repr() of a Python float round-trips exactly.
        lines += ["[[key]]", f"position = [{x!r}, {y!r}, {z!r}]", f"radius = {radius!r}", ""]
    return "\n".join(lines)
