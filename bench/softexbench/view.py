"""The renderer benchmarks' shared view (render.py and raytrace.py): image size, threads,
camera, light and materials, and the twin scene files, softex TOML and POV-Ray SDL, written
from one key list so that both describe the same surface, seen the same way (render.py's
docstring explains the camera match)."""

from __future__ import annotations

import math

import numpy as np

THREADS = 2
WIDTH, HEIGHT = 640, 480

MAGIC = 0.5
STRENGTH = 1.0

# Camera, light and materials (world coordinates of softex: right-handed, y up).
LOOK_AT = np.array([0.5, 0.5, 0.5])
VIEW_FROM = np.array([0.45, 0.35, 1.0])  # direction from look_at to the eye
DISTANCE = 2.4
EYE = LOOK_AT + VIEW_FROM / np.linalg.norm(VIEW_FROM) * DISTANCE
UP = np.array([0.0, 1.0, 0.0])
FOV_Y = 30.0  # degrees, vertical
LIGHT = np.array([-1.5, 3.5, 3.0])  # point light, white, no fall-off, no shadows
BACKGROUND = "#1d2330"
SURFACE = "#d9c7ab"
AMBIENT = 0.1
DIFFUSE = 0.8
SPECULAR = 0.3
SHININESS = 40.0  # POV-Ray roughness = 1 / shininess


def srgb_to_linear(c: float) -> float:
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def hex_linear(h: str) -> list[float]:
    return [srgb_to_linear(int(h[i : i + 2], 16) / 255.0) for i in (1, 3, 5)]


def v3(v) -> str:
    return ", ".join(f"{float(x)!r}" for x in v)


def pov_v3(v) -> str:
    # Fixed-point: POV-Ray's tokenizer takes it without question; 17 decimals keep every bit
    # of the camera vectors that matters.
    return "<" + ", ".join(f"{float(x):.17f}" for x in v) + ">"


def softex_toml(positions: np.ndarray, radius: float, note: str, script: str) -> str:
    """The softex scene (POV-Ray kernel), opening with the comment `note`; `script` (e.g.
    "bench/render.py") is named as its writer."""
    lines = [
        f"# {note}",
        f"# Written by {script}; the POV-Ray twin is the .pov file of the same name.",
        f"magic = {MAGIC!r}",
        'kernel = "povray"',
        f'background = "{BACKGROUND}"',
        f"ambient = [{AMBIENT!r}, {AMBIENT!r}, {AMBIENT!r}]",
        "",
        "[camera]",
        f"position = [{v3(EYE)}]",
        f"look_at = [{v3(LOOK_AT)}]",
        f"up = [{v3(UP)}]",
        f"fov = {FOV_Y!r}",
        "",
        "[[light]]",
        'type = "point"',
        f"position = [{v3(LIGHT)}]",
        "color = [1.0, 1.0, 1.0]",
        "",
        "[surface]",
        f'color = {{ type = "solid", color = "{SURFACE}" }}',
        f"diffuse = {DIFFUSE!r}",
        f"specular = {SPECULAR!r}",
        f"shininess = {SHININESS!r}",
        "",
    ]
    for p in positions.tolist():
        lines += ["[[key]]", f"position = [{v3(p)}]", f"radius = {radius!r}", f"strength = {STRENGTH!r}", ""]
    return "\n".join(lines)


def pov_angle(width: int, height: int) -> float:
    """POV-Ray's `angle` (horizontal fov, degrees) for softex's vertical FOV_Y at W x H."""
    return math.degrees(2 * math.atan(width / height * math.tan(math.radians(FOV_Y) / 2)))


def pov_scene(
    positions: np.ndarray,
    radius: float,
    note: str,
    script: str,
    width: int,
    height: int,
    transparent: bool = True,
) -> str:
    """The POV-Ray twin of `softex_toml(positions, radius, note, script)` at width x height."""
    assert UP.tolist() == [0.0, 1.0, 0.0], "the POV-Ray camera below assumes up = +y (its sky)"
    s = hex_linear(SURFACE)
    bg = hex_linear(BACKGROUND)
    lines = [
        f"// {note}",
        f"// Written by {script} from the same key list as the softex .toml of the same name.",
        "#version 3.7;",
        "global_settings { assumed_gamma 1.0 ambient_light rgb 1 }",
        # transmit 1: transparent in the +UA alpha channel (but black without +UA, so the
        # picture for people uses the opaque colour).
        f"background {{ rgbt <{', '.join(f'{c:.17f}' for c in bg)}, {1 if transparent else 0}> }}",
        "// angle: horizontal fov = 2 atan(W/H tan(vertical fov / 2)); right -x: right-handed.",
        "camera {",
        "  perspective",
        f"  location {pov_v3(EYE)}",
        f"  right -x*{width}/{height}",
        "  up y",
        f"  angle {pov_angle(width, height):.15f}",
        f"  look_at {pov_v3(LOOK_AT)}",
        "}",
        # No shadows, as softex has none: `no_shadow` on the object (a `shadowless` light
        # would also drop the highlights).
        f"light_source {{ {pov_v3(LIGHT)} color rgb 1 }}",
        "blob {",
        f"  threshold {MAGIC!r}",
    ]
    for p in positions.tolist():
        lines.append(f"  sphere {{ <{v3(p)}>, {radius!r}, {STRENGTH!r} }}")
    lines += [
        f"  pigment {{ rgb {pov_v3(s)} }}",
        f"  finish {{ ambient {AMBIENT!r} diffuse {DIFFUSE!r} specular {SPECULAR!r} "
        f"roughness {1 / SHININESS!r} }}",
        "  no_shadow",
        "}",
        "",
    ]
    return "\n".join(lines)
