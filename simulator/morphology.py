"""The two grid operations a room's geometry needs, compiled: exact squared distances and
8-connected components.

They give what ``scipy.ndimage`` gives (``distance_transform_edt`` squared and rounded, and
``label`` with a 3 x 3 structure, components numbered in the raster order of their first cell;
tests hold them equal), without importing SciPy, whose ``ndimage`` took 0.3-0.7 s of every
command that loads a room.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

Mask = npt.NDArray[np.bool_]


@njit(cache=True)
def _squared_distance(feature: npt.NDArray[np.bool_], out: npt.NDArray[np.int64]) -> None:
    rows, cols = feature.shape
    far = (rows + cols) * (rows + cols) + 1
    g = np.empty((rows, cols), np.int64)  # squared distance to the nearest feature in the column
    for c in range(cols):
        last = -1
        for r in range(rows):
            if feature[r, c]:
                last = r
            g[r, c] = (r - last) * (r - last) if last >= 0 else far
        last = -1
        for r in range(rows - 1, -1, -1):
            if feature[r, c]:
                last = r
            if last >= 0 and (last - r) * (last - r) < g[r, c]:
                g[r, c] = (last - r) * (last - r)
    # along each row, the lower envelope of the parabolas g[c'] + (c - c')^2 (Felzenszwalb and
    # Huttenlocher); the values are integers, only the envelope's breakpoints are fractions
    v = np.empty(cols, np.int64)
    z = np.empty(cols + 1, np.float64)
    for r in range(rows):
        f = g[r]
        k = 0
        v[0] = 0
        z[0] = -np.inf
        z[1] = np.inf
        for q in range(1, cols):
            p = v[k]
            s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * (q - p))
            while s <= z[k]:  # z[0] is -inf: k stays >= 0
                k -= 1
                p = v[k]
                s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * (q - p))
            k += 1
            v[k] = q
            z[k] = s
            z[k + 1] = np.inf
        k = 0
        for q in range(cols):
            while z[k + 1] < q:
                k += 1
            p = v[k]
            out[r, q] = f[p] + (q - p) * (q - p)


def squared_distance(feature: Mask, outside: bool = False) -> npt.NDArray[np.int64]:
    """Squared Euclidean distance (cells) from every cell centre to the nearest ``True`` cell's;
    ``(rows + cols)^2 + 1`` or more where there is none. With ``outside``, the cells around the
    grid count as ``True`` too (a wall beyond the edge)."""
    if outside:
        return squared_distance(np.pad(feature, 1, constant_values=True))[1:-1, 1:-1]
    f = np.ascontiguousarray(feature, dtype=np.bool_)
    out = np.empty(f.shape, np.int64)
    if f.size:
        _squared_distance(f, out)
    return out


@njit(cache=True)
def _label8(mask: npt.NDArray[np.bool_], labels: npt.NDArray[np.int32]) -> int:
    rows, cols = mask.shape
    stack = np.empty(rows * cols, np.int64)
    n = 0
    for r0 in range(rows):
        for c0 in range(cols):
            if not mask[r0, c0] or labels[r0, c0] != 0:
                continue
            n += 1
            labels[r0, c0] = n
            stack[0] = r0 * cols + c0
            top = 1
            while top > 0:
                top -= 1
                r, c = divmod(stack[top], cols)
                for dr in range(-1, 2):
                    rr = r + dr
                    if rr < 0 or rr >= rows:
                        continue
                    for dc in range(-1, 2):
                        cc = c + dc
                        if 0 <= cc < cols and mask[rr, cc] and labels[rr, cc] == 0:
                            labels[rr, cc] = n
                            stack[top] = rr * cols + cc
                            top += 1
    return n


def label8(mask: Mask) -> tuple[npt.NDArray[np.int32], int]:
    """The 8-connected components of ``mask``: labels 1..n in the raster order of each
    component's first cell (0 off the mask), and n."""
    m = np.ascontiguousarray(mask, dtype=np.bool_)
    labels = np.zeros(m.shape, np.int32)
    n = int(_label8(m, labels)) if m.size else 0
    return labels, n
