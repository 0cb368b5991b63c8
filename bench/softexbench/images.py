"""Reading renders back and comparing two renderers' coverage: the coverage masks' IoU, the
coverage centroids, the edge error against a reference, and a side-by-side picture."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

# The coverage checks of the renderer benchmarks (the scripts fail below / above these).
IOU_MIN = 0.97
CENTROID_MAX_PX = 0.1


def read_rgba(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        return np.asarray(im.convert("RGBA"), dtype=np.float64) / 255.0


def read_alpha(path: Path) -> np.ndarray:
    """The image's alpha channel in [0, 1]."""
    return read_rgba(path)[..., 3]


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of the coverage masks (alpha >= 1/2)."""
    ma, mb = a >= 0.5, b >= 0.5
    union = np.count_nonzero(ma | mb)
    return np.count_nonzero(ma & mb) / union if union else 1.0


def centroid(a: np.ndarray) -> np.ndarray:
    """Coverage-weighted centroid (x, y) in pixels."""
    y, x = np.mgrid[: a.shape[0], : a.shape[1]]
    return np.array([(a * x).sum(), (a * y).sum()]) / a.sum()


def edge_errors(ref: np.ndarray, tests: dict[str, np.ndarray]) -> dict:
    """Mean |alpha - alpha_ref| over the edge pixels: those where the reference or any test
    image is partly covered (0 < alpha < 1 at 8 bits)."""
    partial = lambda a: (a > 0.5 / 255) & (a < 1 - 0.5 / 255)  # noqa: E731
    edge = partial(ref)
    for a in tests.values():
        edge |= partial(a)
    n = int(np.count_nonzero(edge))
    out = {"edge_pixels": n}
    for name, a in tests.items():
        d = a[edge] - ref[edge]
        out[name] = {"mae": float(np.mean(np.abs(d))) if n else 0.0, "bias": float(np.mean(d)) if n else 0.0}
    return out


def side_by_side(left: Path, right: Path, out: Path, gap: int = 4):
    a = np.asarray(Image.open(left).convert("RGB"))
    b = np.asarray(Image.open(right).convert("RGB"))
    h = max(a.shape[0], b.shape[0])
    canvas = np.full((h, a.shape[1] + gap + b.shape[1], 3), 255, dtype=np.uint8)
    canvas[: a.shape[0], : a.shape[1]] = a
    canvas[: b.shape[0], a.shape[1] + gap :] = b
    Image.fromarray(canvas).save(out, optimize=True)
