"""The per-block EMG work of the estimator, compiled with numba.

:func:`emg_chunk` is the arithmetic of one chunk of
:meth:`EMGProcessor.process <teleimp_sim.estimation.emg_processing.EMGProcessor.process>`:
the two lifted filter stages (band-pass and mains resonator with the raw samples and their first
differences, then the envelope and the fast detection envelopes of the rectified band and mains
parts) as the matrix products of :mod:`teleimp_sim.estimation.emg_processing` describes them,
the peak and step maxima the fault detection reads, and the MVC normalization.
:func:`scan_emg_block` is the validity scan of
:meth:`StiffnessEstimator.push_emg_block
<teleimp_sim.estimation.estimator.StiffnessEstimator.push_emg_block>`.
``tests/test_estimation_compiled_emg.py`` holds both equal to numpy evaluations of the same
formulas. Compiled functions are cached on disk (``cache=True``); each has one signature
(C-contiguous float64 arrays, inputs possibly read-only), so other arguments raise TypeError
instead of compiling.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba import types as nt

# slots of emg_chunk's output vector ``out``
O_PEAK = 0  # (2) largest |x| of the chunk per electrode [V] (NaN if any sample is NaN)
O_STEP = 2  # (2) largest |x[i] - x[i-1]| per electrode [V]
O_BAND = 4  # (2) fast (20 Hz) envelope of the rectified band after the chunk [V]
O_MAINS = 6  # (2) fast envelope of the rectified mains part after the chunk [V]
N_OUT = 8

# input arrays may be read-only (a cached validity mask, a caller's buffer)
_RO1 = nt.Array(nt.float64, 1, "C", readonly=True)
_RO2 = nt.Array(nt.float64, 2, "C", readonly=True)
_F1, _F2 = nt.float64[::1], nt.float64[:, ::1]


@njit(cache=True, nogil=True, error_model="numpy")
def _nanmax(m: float, v: float) -> float:  # pragma: no cover - compiled
    """``np.maximum(m, v)``: NaN once either is NaN."""
    if m != m or v != v:
        return math.nan
    return v if v > m else m


@njit(
    nt.void(_RO2, _RO2, _F2, _F2, _RO2, _RO1, _F2, _F1),
    cache=True,
    nogil=True,
    error_model="numpy",
)
def emg_chunk(
    M1: np.ndarray,
    M2: np.ndarray,
    s1: np.ndarray,
    s2: np.ndarray,
    x: np.ndarray,
    inv_mvc: np.ndarray,
    p: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """One chunk of n raw samples x (n, 2) [V], both electrodes (columns) alike.

    Stage 1: ``w = M1 [s1; x]`` (rows: band, mains, x, first differences of x, n each, then
    the next filter states and the last sample); stage 2: ``v = M2 [s2; |w[:2n]|]`` (rows: the
    envelope at the m output samples, then the next envelope and detection states). Writes
    ``s1 <- w[4n:]``, ``s2 <- v[m:]`` in place, ``p = v[:m] * inv_mvc`` (m, 2) and ``out``
    (slots O_*): the maxima of ``|w[2n:3n]|`` and ``|w[3n:4n]|`` (NaN propagating, as
    ``np.maximum.reduce``) and the detection envelopes ``v[m + 3]``, ``v[m + 5]``.
    """
    n = x.shape[0]
    ns1 = s1.shape[0]
    ns2 = s2.shape[0]
    m = p.shape[0]
    a = np.empty((2 * n, 2))  # |band|, |mains|: stage 2's input
    new1 = np.empty((ns1, 2))
    peak_b = peak_t = step_b = step_t = -math.inf
    for r in range(4 * n + ns1):  # both electrodes at once: M1 read once
        acc_b = 0.0
        acc_t = 0.0
        for k in range(ns1):
            mk = M1[r, k]
            acc_b += mk * s1[k, 0]
            acc_t += mk * s1[k, 1]
        for k in range(n):
            mk = M1[r, ns1 + k]
            acc_b += mk * x[k, 0]
            acc_t += mk * x[k, 1]
        if r < 2 * n:
            a[r, 0] = abs(acc_b)
            a[r, 1] = abs(acc_t)
        elif r < 3 * n:
            peak_b = _nanmax(peak_b, abs(acc_b))
            peak_t = _nanmax(peak_t, abs(acc_t))
        elif r < 4 * n:
            step_b = _nanmax(step_b, abs(acc_b))
            step_t = _nanmax(step_t, abs(acc_t))
        else:
            new1[r - 4 * n, 0] = acc_b
            new1[r - 4 * n, 1] = acc_t
    out[O_PEAK], out[O_PEAK + 1] = peak_b, peak_t
    out[O_STEP], out[O_STEP + 1] = step_b, step_t
    s1[:, :] = new1
    new2 = np.empty((ns2, 2))
    for r in range(m + ns2):
        acc_b = 0.0
        acc_t = 0.0
        for k in range(ns2):
            mk = M2[r, k]
            acc_b += mk * s2[k, 0]
            acc_t += mk * s2[k, 1]
        for k in range(2 * n):
            mk = M2[r, ns2 + k]
            acc_b += mk * a[k, 0]
            acc_t += mk * a[k, 1]
        if r < m:
            p[r, 0] = acc_b * inv_mvc[0]
            p[r, 1] = acc_t * inv_mvc[1]
        else:
            new2[r - m, 0] = acc_b
            new2[r - m, 1] = acc_t
    s2[:, :] = new2
    out[O_BAND], out[O_BAND + 1] = s2[3, 0], s2[3, 1]
    out[O_MAINS], out[O_MAINS + 1] = s2[5, 0], s2[5, 1]


@njit(
    nt.int64(_RO2, nt.Array(nt.boolean, 1, "C", readonly=True), nt.boolean),
    cache=True,
    nogil=True,
    error_model="numpy",
)
def scan_emg_block(p: np.ndarray, valid: np.ndarray, all_valid: bool) -> int:  # pragma: no cover
    """The last valid sample of a processed block p (m, 2) with validity ``valid`` (m,) (every
    sample when ``all_valid``): its index, -1 when there is none, or ``-2 - j`` when the first
    valid sample with a non-finite value is sample j."""
    last = -1
    for j in range(p.shape[0]):
        if all_valid or valid[j]:
            if not (math.isfinite(p[j, 0]) and math.isfinite(p[j, 1])):
                return -2 - j
            last = j
    return last
