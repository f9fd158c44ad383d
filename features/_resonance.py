"""The compiled fit of a broadband resonance between spectral lines (numba): the ``resonance``
indicator group's kernel (:func:`resonance_peak`, from :func:`features.window.speed_step`).

Its pieces are tested on their own (``tests/test_housing.py``): the Newton steps against scipy's
Nelder-Mead on the same likelihood, the whole fit against a Lorentzian's periodograms and the
simulated rig's housing mode.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["FIT_REACH", "LINE_OVER_LOCAL", "MAX_STEPS", "resonance_fit_bins", "resonance_mask", "resonance_peak",
           "resonance_start", "whittle_lorentzian"]  # fmt: skip

LINE_OVER_LOCAL = 6.0
"""A line is there where its peak bin's power is this many times the local median. A periodogram bin
of noise alone (exponential, median 0.69 x its mean) passes it with probability e^-4.16 = 1.6 %, so
about 5 % of the absent lines mask their few bins for nothing; a lower factor (4) left the fit to
fewer bins, a higher one (10) left weak sidebands on the resonance's flank and pulled it 0.3 % off
(measured on the scuffing rig's simulated logs)."""


MAX_STEPS = 12
"""Newton steps before the fit gives up and the start stands: a band the model describes converges in
4-6 (measured on the rig's housing mode and on Lorentzian periodograms); one it does not (no
resonance, or lines everywhere) wanders for 15-40 at 3-4 us a step."""

FIT_REACH = 6.0
"""How many half-power widths of the start either side a resonance is fitted over."""


@nb.njit(cache=True)
def resonance_mask(power: np.ndarray, a: int, exclude_hz: np.ndarray, exclude_bins: int, df: float) -> np.ndarray:
    """Which bins of the band ``power[a:]`` a line covers. An `exclude_hz` line is there when the
    largest of its three nearest bins exceeds :data:`LINE_OVER_LOCAL` x the median of the 31 bins
    around it (the local level: the floor, or the resonance's flank); it then covers at least
    `exclude_bins` either side, and as far as its Hann leakage stays above the local level. The
    Hann window's sidelobes fall as 1 / (pi d^3) in amplitude at d bins from a line, so a line R
    times the level in power leaks above it out to d = (R / pi^2)^(1/6); one bin more is taken. A
    line that is not there leaves the resonance's bins to the fit."""
    m = len(power)
    mask = np.zeros(m, dtype=np.bool_)
    for e in exclude_hz:
        if not math.isfinite(e):
            continue
        c = int(round(e / df)) - a
        if c < -1 or c > m:
            continue
        peak = 0.0
        for k in range(c - 1, c + 2):
            if 0 <= k < m and power[k] > peak:
                peak = power[k]
        local = np.median(power[max(c - 15, 0) : min(c + 16, m)])
        if not (local > 0.0 and peak > LINE_OVER_LOCAL * local):
            continue
        half = max(exclude_bins, int(math.ceil((peak / local / math.pi**2) ** (1.0 / 6.0))) + 1)
        for k in range(c - half, c + half + 1):
            if 0 <= k < m:
                mask[k] = True
    return mask


@nb.njit(cache=True, error_model="numpy")
def _whittle(k: np.ndarray, p: np.ndarray, n: np.ndarray, theta: np.ndarray) -> float:
    """The Whittle negative log-likelihood sum n (log m + p / m) of the bin groups at `k` with mean
    powers `p` over `n` bins each, under the Lorentzian m = c0 + A / (1 + ((k - kc) / g)^2), theta
    = (kc, log g, log A, log c0)."""
    for v in theta:
        if not abs(v) < 700.0:  # also NaN: no model there
            return np.inf
    kc, ig, amp, c0 = theta[0], math.exp(-theta[1]), math.exp(theta[2]), math.exp(theta[3])
    s = 0.0
    for i in range(len(k)):
        u = (k[i] - kc) * ig
        mk = c0 + amp / (1.0 + u * u)
        if not mk > 0.0:
            return np.inf
        s += n[i] * (math.log(mk) + p[i] / mk)
    return s


@nb.njit(cache=True)
def _solve4(a: np.ndarray, b: np.ndarray, x: np.ndarray) -> bool:
    """x = a^-1 b for a 4 x 4 `a` by Gaussian elimination with partial pivoting, in place (`a` and
    `b` are overwritten); False where `a` is singular. (numpy's solve costs more than the fit's own
    arithmetic at this size.)"""
    n = 4
    for c in range(n):
        piv = c
        for r in range(c + 1, n):
            if abs(a[r, c]) > abs(a[piv, c]):
                piv = r
        if not abs(a[piv, c]) > 0.0:
            return False
        if piv != c:
            for j in range(n):
                a[c, j], a[piv, j] = a[piv, j], a[c, j]
            b[c], b[piv] = b[piv], b[c]
        for r in range(c + 1, n):
            f = a[r, c] / a[c, c]
            for j in range(c, n):
                a[r, j] -= f * a[c, j]
            b[r] -= f * b[c]
    for r in range(n - 1, -1, -1):
        acc = b[r]
        for j in range(r + 1, n):
            acc -= a[r, j] * x[j]
        x[r] = acc / a[r, r]
    return True


@nb.njit(cache=True, error_model="numpy")
def whittle_lorentzian(k: np.ndarray, p: np.ndarray, n: np.ndarray, theta0: np.ndarray) -> np.ndarray:
    """The Lorentzian over a flat floor, m = c0 + A / (1 + ((k - kc) / g)^2), that maximises Whittle's
    likelihood of periodogram bin groups -- centred at `k` (bin numbers), mean power `p`, `n` bins
    each (a mean of n exponential bins: n (log m + p / m) of the negative log-likelihood) -- from
    theta0 = (kc, log g, log A, log c0).

    Newton's method on the cost f = sum n (log m + p / m): gradient sum n (1/m - p/m^2) J and
    Hessian sum n [(2p/m^3 - 1/m^2) J J' + (1/m - p/m^2) d2m] with m's gradient J and Hessian d2m
    (L = 1 / (1 + u^2), u = (k - kc) / g: L' = -2 u L^2, L'' = (6 u^2 - 2) L^3), with
    Levenberg-Marquardt damping by the Fisher information's diagonal (sum n J^2 / m^2), a step
    taken only where it lowers the cost. (Fisher scoring alone converges linearly here: a
    periodogram's bins scatter 100 %, and its steps overshoot by 1.7x, measured.) Returns (kc,
    log g, log A, log c0, converged 1 / 0)."""
    theta = theta0.copy()
    out = np.full(5, np.nan)
    cost = _whittle(k, p, n, theta)
    if not math.isfinite(cost):
        return out
    lam = 1e-3
    hess = np.empty((4, 4))
    fisher = np.empty(4)
    grad = np.empty(4)
    jac = np.empty(4)
    trial = np.empty(4)
    step = np.zeros(4)
    damped = np.empty((4, 4))
    rhs = np.empty(4)
    converged = False
    for _ in range(MAX_STEPS):
        kc, g, amp, c0 = theta[0], math.exp(theta[1]), math.exp(theta[2]), math.exp(theta[3])
        ig = 1.0 / g
        hess[:] = 0.0
        grad[:] = 0.0
        fisher[:] = 0.0
        for i in range(len(k)):
            u = (k[i] - kc) * ig
            lo = 1.0 / (1.0 + u * u)
            d1 = -2.0 * u * lo * lo  # L'(u)
            d2 = (6.0 * u * u - 2.0) * lo * lo * lo  # L''(u)
            mk = c0 + amp * lo
            jac[0] = -amp * d1 * ig
            jac[1] = -amp * u * d1
            jac[2] = amp * lo
            jac[3] = c0
            im = 1.0 / mk
            a1 = n[i] * (im - p[i] * im * im)  # df/dm
            a2 = n[i] * (2.0 * p[i] * im - 1.0) * im * im  # d2f/dm2
            for a in range(4):
                grad[a] += a1 * jac[a]
                fisher[a] += n[i] * jac[a] * jac[a] * im * im
                for b in range(a, 4):
                    hess[a, b] += a2 * jac[a] * jac[b]
            # m's own second derivatives
            hess[0, 0] += a1 * amp * d2 * ig * ig
            hess[0, 1] += a1 * amp * ig * (u * d2 + d1)
            hess[1, 1] += a1 * amp * (u * d1 + u * u * d2)
            hess[0, 2] += a1 * jac[0]
            hess[1, 2] += a1 * jac[1]
            hess[2, 2] += a1 * jac[2]
            hess[3, 3] += a1 * jac[3]
        for a in range(4):
            for b in range(a):
                hess[a, b] = hess[b, a]
        if not (np.all(np.isfinite(hess)) and np.all(np.isfinite(grad))):
            break
        taken = False
        for _try in range(16):
            damped[:] = hess
            for a in range(4):
                damped[a, a] += lam * fisher[a] + 1e-12
                rhs[a] = -grad[a]
            if not _solve4(damped, rhs, step):
                lam = max(lam * 10.0, 1e-3)
                continue
            for a in range(4):
                trial[a] = theta[a] + step[a]
            c_trial = _whittle(k, p, n, trial)
            if c_trial <= cost:
                theta[:] = trial
                cost = c_trial
                lam = max(lam * 0.1, 1e-9)
                taken = True
                break
            lam = max(lam * 10.0, 1e-3)
        # converged: no step lowers the cost (at the minimum to the solver's precision), or the
        # centre moves by less than 1e-3 of a bin and the width by less than 1e-4 of itself
        if not taken or (abs(step[0]) < 1e-3 and abs(step[1]) < 1e-4):
            converged = True
            break
    out[:4] = theta
    out[4] = 1.0 if converged else 0.0
    return out


@nb.njit(cache=True)
def resonance_start(filled: np.ndarray, smooth_bins: int) -> np.ndarray:
    """Where a resonance fit starts, from a band's power `filled` (lines filled in): the moving
    average over `smooth_bins` locates the peak and its half-power width; the centre is the centroid
    of the power above the band's median over ``centre +- 1.5 x`` the half-width, re-centred three
    times. Returns (centre bin, half-power width in bins, smoothed peak, median floor)."""
    m = len(filled)
    half = smooth_bins // 2
    sm = np.empty(m)
    csum = np.zeros(m + 1)
    for k in range(m):
        csum[k + 1] = csum[k] + filled[k]
    for k in range(m):
        i0 = max(k - half, 0)
        i1 = min(k + half + 1, m)
        sm[k] = (csum[i1] - csum[i0]) / (i1 - i0)
    kmax = 0
    for k in range(1, m):
        if sm[k] > sm[kmax]:
            kmax = k
    floor = np.median(filled)
    level = 0.5 * (sm[kmax] + floor)
    i0 = kmax
    while i0 > 0 and sm[i0 - 1] > level:
        i0 -= 1
    i1 = kmax
    while i1 < m - 1 and sm[i1 + 1] > level:
        i1 += 1
    width = i1 - i0 + 1
    reach = max(1.5 * 0.5 * width, 2.0)
    centre = float(kmax)
    for _ in range(3):
        j0 = max(int(math.floor(centre - reach)), 0)
        j1 = min(int(math.ceil(centre + reach)), m - 1)
        num = 0.0
        den = 0.0
        for k in range(j0, j1 + 1):
            w = filled[k] - floor
            num += k * w
            den += w
        if den <= 0.0:
            break
        centre = num / den
    return np.array([centre, float(width), sm[kmax], floor])


@nb.njit(cache=True)
def resonance_fit_bins(power: np.ndarray, keep: np.ndarray, centre: float, width: float) -> np.ndarray:
    """The bin groups a resonance is fitted on, (3, groups): centre bin, mean power, bins. The kept
    bins within :data:`FIT_REACH` half-widths (``width / 2``, at least 25 bins) of the start's
    centre -- the Lorentzian is 1/37 of its peak at 6 half-widths, so the floor is in reach and
    the band's far bins add cost, not information -- taken in runs of consecutive kept bins of at
    most a quarter of the half-width (a mean of n bins is as informative as the n bins where the
    spectrum is flat across them; the fit's cost falls n-fold)."""
    half = 0.5 * width
    reach = max(FIT_REACH * half, 25.0)
    lo = max(int(math.floor(centre - reach)), 0)
    hi = min(int(math.ceil(centre + reach)), len(keep) - 1)
    group = max(int(0.25 * half), 1)
    out = np.empty((3, hi - lo + 1))
    g = 0
    k = lo
    while k <= hi:
        if not keep[k]:
            k += 1
            continue
        s_k = 0.0
        s_p = 0.0
        cnt = 0
        while k <= hi and keep[k] and cnt < group:
            s_k += k
            s_p += power[k]
            cnt += 1
            k += 1
        out[0, g] = s_k / cnt
        out[1, g] = s_p / cnt
        out[2, g] = cnt
        g += 1
    return out[:, :g].copy()


@nb.njit(cache=True)
def resonance_peak(
    amplitude: np.ndarray, df: float, lo_hz: float, hi_hz: float, exclude_hz: np.ndarray, exclude_bins: int, smooth_bins: int
) -> np.ndarray:
    """The broadband resonance in ``[lo, hi]`` of one Hann amplitude spectrum, by maximum likelihood.

    1. Power per bin; the bins a line covers (:func:`resonance_mask`: the mesh harmonics and their
       sidebands in `exclude_hz`) are left out.
    2. A start (:func:`resonance_start`) on the power with the left-out bins filled from their kept
       neighbours.
    3. The fit (:func:`whittle_lorentzian`): a Lorentzian over a flat floor, m = c0 + A / (1 + ((f
       - f_c) / g)^2) -- the shape of a lightly damped mode's response to broadband excitation
       near its peak (:mod:`twin.housing`) -- to the kept bins near the start, in short runs
       (:func:`resonance_fit_bins`), by Whittle's likelihood (a periodogram bin is m times an
       exponential variable), on the power over the start's floor. Where it does not converge
       inside the band, the start.

    Returns (centre f_c Hz, half-power width 2 g Hz, peak-to-floor power ratio (A + c0) / c0).
    """
    n_bins = len(amplitude)
    a = max(int(math.ceil(lo_hz / df)), 1)
    b = min(int(math.floor(hi_hz / df)), n_bins - 1)
    out = np.full(3, np.nan)
    m = b - a + 1
    if m < 3 * smooth_bins:
        return out
    p = np.empty(m)
    for k in range(m):
        v = amplitude[a + k]
        p[k] = v * v
    mask = resonance_mask(p, a, exclude_hz, exclude_bins, df)
    keep = ~mask
    if np.sum(keep) < 2 * smooth_bins:
        return out
    filled = p.copy()
    for k in range(m):
        if mask[k]:
            lft = k
            while lft >= 0 and mask[lft]:
                lft -= 1
            rgt = k
            while rgt < m and mask[rgt]:
                rgt += 1
            s = 0.0
            cnt = 0
            if lft >= 0:
                s += p[lft]
                cnt += 1
            if rgt < m:
                s += p[rgt]
                cnt += 1
            filled[k] = s / cnt if cnt > 0 else 0.0
    start = resonance_start(filled, smooth_bins)
    centre, width, peak, floor = start[0], start[1], start[2], start[3]
    if not floor > 0.0:
        return out
    out[0] = (a + centre) * df
    out[1] = width * df
    out[2] = peak / floor
    groups = resonance_fit_bins(p, keep, centre, width)
    theta0 = np.array([centre, math.log(max(0.5 * width, 1.0)), math.log(max(peak / floor - 1.0, 1e-3)), 0.0])
    fit = whittle_lorentzian(groups[0], groups[1] / floor, groups[2], theta0)
    if fit[4] == 1.0 and 0.0 <= fit[0] <= m - 1:
        c0 = math.exp(fit[3])
        out[0] = (a + fit[0]) * df
        out[1] = 2.0 * math.exp(fit[1]) * df
        out[2] = (math.exp(fit[2]) + c0) / c0  # a ratio: the floor's scale cancels
    return out
