"""The response surface's evaluation at one point, compiled: the Kalman filter calls it at every
update (:meth:`twin.kalman.StiffnessFilter.step`), where numpy's per-call overhead on arrays of a few
dozen values was a fifth of the update. :meth:`twin.surface.ResponseSurface.slice_at` with
:func:`twin.surface.piecewise_cubic` is the reference it is tested against."""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["value_and_slope"]


@nb.njit(cache=True, nogil=True)
def _bracket(nodes: np.ndarray, x: float) -> tuple[int, float]:  # pragma: no cover - compiled
    """(i, f): `x` (clamped to the nodes) between nodes i and i + 1 at fraction f."""
    n = len(nodes)
    x = min(max(x, nodes[0]), nodes[n - 1])
    i = 0
    while i < n - 2 and nodes[i + 1] <= x:
        i += 1
    return i, (x - nodes[i]) / (nodes[i + 1] - nodes[i])


@nb.njit(cache=True, nogil=True)
def value_and_slope(
    coef: np.ndarray, speeds: np.ndarray, torques: np.ndarray, nodes: np.ndarray, speed: float, torque: float, x: float
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """The surface's log indicators and their derivative in the stiffness factor at (`speed`,
    `torque`, `x`): `coef` (speeds, torques, intervals, 4, K) blended bilinearly between the four
    (speed, torque) nodes around the point (clamped to the grid), the cubic of the interval `x` falls
    in evaluated, extrapolated linearly beyond the s nodes."""
    i, fi = _bracket(speeds, speed)
    j, fj = _bracket(torques, torque)
    n = len(nodes)
    xc = min(max(x, nodes[0]), nodes[n - 1])
    k = 0
    while k < n - 2 and nodes[k + 1] <= xc:
        k += 1
    t = xc - nodes[k]
    w00, w10, w01, w11 = (1 - fi) * (1 - fj), fi * (1 - fj), (1 - fi) * fj, fi * fj
    m = coef.shape[4]
    value = np.empty(m)
    slope = np.empty(m)
    for q in range(m):
        c = np.empty(4)
        for p in range(4):
            c[p] = (w00 * coef[i, j, k, p, q] + w10 * coef[i + 1, j, k, p, q]
                    + w01 * coef[i, j + 1, k, p, q] + w11 * coef[i + 1, j + 1, k, p, q])  # fmt: skip
        v = ((c[0] * t + c[1]) * t + c[2]) * t + c[3]
        s = (3.0 * c[0] * t + 2.0 * c[1]) * t + c[2]
        value[q] = v + s * (x - xc)
        slope[q] = s
    return value, slope
