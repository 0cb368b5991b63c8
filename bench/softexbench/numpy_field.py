"""The numpy peer of the field evaluation (float64, single-threaded): F on a lattice by
per-key splatting (the field and polygonizer benchmarks), and F at scattered points (the field
benchmark)."""

from __future__ import annotations

import math

import numpy as np

# Wyvill kernel in u = (d/R)^2: 1 - 22/9 u + 17/9 u^2 - 4/9 u^3 = (1 - u)^2 (1 - 4/9 u).
C1, C2, C3 = -22.0 / 9.0, 17.0 / 9.0, -4.0 / 9.0

def wyvill_inplace(u: np.ndarray) -> np.ndarray:
    """K(u) for u = (d/R)^2, in place; 0 for u >= 1 (u is clamped to 1, where K = 0 exactly)."""
    np.minimum(u, 1.0, out=u)
    w = 1.0 - u
    w *= w
    u *= C3
    u += 1.0
    u *= w
    return u


def numpy_grid(centers: np.ndarray, radii: np.ndarray, n: int, out: np.ndarray) -> np.ndarray:
    """F on the n^3 lattice over [0, 1]^3 into `out` (shape (n, n, n), indexed [k, j, i]):
    per-key splatting over the key's bounding box of lattice points, with separable squared
    distances. Keys are visited sorted by (z, y, x) for memory locality (the lexsort is timed;
    it changes the summation order, hence rounding only, ~1e-16)."""
    h = 1.0 / (n - 1)
    coord = np.arange(n, dtype=np.float64) * h
    out.fill(0.0)
    order = np.lexsort((centers[:, 0], centers[:, 1], centers[:, 2]))
    for (cx, cy, cz), r in zip(centers[order].tolist(), radii[order].tolist()):
        i0, i1 = max(math.ceil((cx - r) / h), 0), min(math.floor((cx + r) / h), n - 1)
        j0, j1 = max(math.ceil((cy - r) / h), 0), min(math.floor((cy + r) / h), n - 1)
        k0, k1 = max(math.ceil((cz - r) / h), 0), min(math.floor((cz + r) / h), n - 1)
        if i0 > i1 or j0 > j1 or k0 > k1:
            continue
        inv = 1.0 / (r * r)
        dx = coord[i0 : i1 + 1] - cx
        dy = coord[j0 : j1 + 1] - cy
        dz = coord[k0 : k1 + 1] - cz
        ux = dx * dx * inv
        uy = dy * dy * inv
        uz = dz * dz * inv
        u = uz[:, None, None] + (uy[:, None] + ux[None, :])[None, :, :]
        out[k0 : k1 + 1, j0 : j1 + 1, i0 : i1 + 1] += wyvill_inplace(u)
    return out


def numpy_points(centers: np.ndarray, radii: np.ndarray, pts: np.ndarray, div: int = 3) -> np.ndarray:
    """F at each point. Points are binned into columns along x (square cells of side
    max(R)/div in y and z) and sorted with argsort by (column, x), so within a column the
    points are ordered by x. For each key, the columns its support ball crosses and, in
    each, the exact x interval of the ball over that column (found with searchsorted) give
    the candidate points; the key is evaluated against only those (gather, evaluate,
    scatter-add). Binning and sorting are part of the timed work."""
    cell = float(radii.max()) / div
    lo = np.minimum(pts.min(axis=0), (centers - radii[:, None]).min(axis=0))
    hi = np.maximum(pts.max(axis=0), (centers + radii[:, None]).max(axis=0))
    ny, nz = (max(int(math.ceil((hi[a] - lo[a]) / cell)), 1) for a in (1, 2))
    cj = np.minimum(((pts[:, 1] - lo[1]) / cell).astype(np.int64), ny - 1)
    ck = np.minimum(((pts[:, 2] - lo[2]) / cell).astype(np.int64), nz - 1)
    xscale = 1.0 / (hi[0] - lo[0] + 1.0)  # x mapped into [0, 1)
    skey = (cj + ny * ck) * 2.0 + (pts[:, 0] - lo[0]) * xscale
    order = np.argsort(skey)
    skey = skey[order]
    sp = pts[order]
    xs, ys, zs = (np.ascontiguousarray(sp[:, a]) for a in range(3))
    acc = np.zeros(len(pts))
    for (cx, cy, cz), r in zip(centers.tolist(), radii.tolist()):
        j0, j1 = max(int((cy - r - lo[1]) / cell), 0), min(int((cy + r - lo[1]) / cell), ny - 1)
        k0, k1 = max(int((cz - r - lo[2]) / cell), 0), min(int((cz + r - lo[2]) / cell), nz - 1)
        jj = np.arange(j0, j1 + 1)
        kk = np.arange(k0, k1 + 1)
        # Distance in y (z) from the centre to each row (layer) of cells.
        ylo = lo[1] + jj * cell
        dy = np.maximum(np.maximum(ylo - cy, cy - (ylo + cell)), 0.0)
        zlo = lo[2] + kk * cell
        dz = np.maximum(np.maximum(zlo - cz, cz - (zlo + cell)), 0.0)
        w2 = r * r - (dz[:, None] ** 2 + dy[None, :] ** 2)
        crossed = w2 > 0
        base = (jj[None, :] + ny * kk[:, None])[crossed] * 2.0
        # Half-width of the ball over the column, widened a little so no point is missed.
        w = np.sqrt(w2[crossed]) * (1 + 1e-9) + 1e-12
        a = np.searchsorted(skey, base + (cx - w - lo[0]) * xscale)
        b = np.searchsorted(skey, base + (cx + w - lo[0]) * xscale, side="right")
        ln = b - a
        tot = int(ln.sum())
        if tot == 0:
            continue
        idx = np.repeat(a - (np.cumsum(ln) - ln), ln) + np.arange(tot)
        d = xs[idx]
        d -= cx
        u = d * d
        d = ys[idx]
        d -= cy
        d *= d
        u += d
        d = zs[idx]
        d -= cz
        d *= d
        u += d
        u *= 1.0 / (r * r)
        acc[idx] += wyvill_inplace(u)  # idx has no repeats within one key
    out = np.empty(len(pts))
    out[order] = acc
    return out
