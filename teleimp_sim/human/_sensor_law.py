"""The per-frame arithmetic of the subject's sensors, compiled with numba.

* :func:`marker_frame`: one motion-capture frame of
  :meth:`~teleimp_sim.human.markers.MarkerSynth.frame_from_data` (landmarks and hand cluster
  read from ``MjData``'s site poses and expressed in {b}, the soft-tissue offsets, the noise
  and the occlusions of the frame);
* :func:`emg_emit`: one block of raw sEMG of :class:`~teleimp_sim.human.emg.EMGSynth` (the
  electrodes' amplitudes written into the electromechanical delay line, the delayed
  amplitudes times the unit band-limited noise plus the floor, the amplifier's clipping).

The random numbers are not drawn here: the synthesizers draw them with their
``numpy.random.Generator`` in chunks, as before, and the kernels read them, so a seed gives the
same numbers as the numpy implementation. ``tests/test_human_kernels.py`` checks the kernels
against plain numpy evaluations of the same formulas. Compiled functions are cached on disk
(``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# rows of the marker geometry ``G`` (7 x 3; marker_frame)
G_HAND = 0  # the hand cluster in frame 7 plus the hand's soft-tissue offset [m], 3 rows
G_SHOULDER = 3  # soft-tissue offset of the shoulder marker, in {b} [m]
G_ELBOW = 4  # of the elbow marker, in the upper arm's frame 3 [m]
G_WRIST = 5  # of the wrist marker, in the forearm's frame 5 [m]
N_G = 6

# slots of the marker site table ``ids`` (marker_frame)
I_SHOULDER, I_ELBOW, I_WRIST, I_PALM = 0, 1, 2, 3  # site ids
I_BASE = 4  # body id of {b}
I_IN_WORLD = 5  # 1: {b} is the world frame (no transform)
I_TISSUE = 6  # 1: soft-tissue offsets on
N_I = 7

# slots of the EMG integer state ``st`` (emg_emit)
ST_WP = 0  # write position of the delay line
ST_POS = 1  # read position in the noise buffers
ST_DELAY = 2  # electromechanical delay [samples]
N_ST = 3

# slots of the EMG float state ``cf`` (emg_emit)
CF_AMP_B = 0  # biceps RMS at full activation [V]
CF_AMP_T = 1  # triceps RMS at full activation [V]
CF_RANGE = 2  # amplifier range [V]
CF_AMP_MAX = 3  # largest amplitude written so far [V]
CF_BOUND_W = 4  # largest |unit band noise| in the buffer
CF_BOUND_F = 5  # largest |floor noise| in the buffer [V]
CF_MODULATE = 6  # 1: the raw signal is amplitude x band noise (0: a motor-unit pool's)
CF_CLIP = 7  # 1: clip here when the bound says a sample may reach the range (no faults)
CF_LAST_B = 8  # biceps electrode level of the last sample emitted (or of the reset) [-]
CF_LAST_T = 9  # triceps electrode level of the last sample emitted [-]
N_CF = 10

# emg_follow's status
OK = 0
BAD_LEVEL = 1  # the heads' electrode level is outside [0, 1] (or NaN): nothing was emitted

# emg_emit's modes: how ``levels`` gives the block's electrode activations
PER_SAMPLE = 0  # levels (n, 2), one row per sample
HELD = 1  # levels (1, 2), held over the block
RAMP = 2  # levels (2, 2), rows start (the sample before the block) and end (its last)


@njit(cache=True, nogil=True)
def _to_b(v: np.ndarray, R: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover
    """``out = v R`` (a world vector to {b}: ``R_wb^T v``, R row-major 3x3 as 9 floats)."""
    x, y, z = v[0], v[1], v[2]
    for j in range(3):
        out[j] = x * R[j] + y * R[3 + j] + z * R[6 + j]


@njit(cache=True, nogil=True)
def marker_frame(
    site_xpos: np.ndarray,
    site_xmat: np.ndarray,
    xpos: np.ndarray,
    xmat: np.ndarray,
    ids: np.ndarray,
    G: np.ndarray,
    noise: np.ndarray,
    mask: np.ndarray,
    k: int,
    out: np.ndarray,
) -> bool:  # pragma: no cover - compiled
    """One frame into ``out`` (6, 3) [m] (rows shoulder, elbow, wrist, three hand-cluster
    markers); False (``out`` then undefined) if the true markers are not finite.

    With ``p`` the sites' world positions, ``R`` their orientations and (``p_wb``, ``R_wb``)
    the pose of {b} (identity when ``ids[I_IN_WORLD]``): the landmark markers
    ``(p - p_wb) R_wb`` and the hand markers ``(p_palm - p_wb + R_palm h_i) R_wb`` with
    ``h_i = G[G_HAND + i]``; with soft tissue, the shoulder marker moves by its offset in
    {b}, the elbow and wrist markers by ``R_seg o`` (their segments' sites), in {b}. Then the
    frame's noise ``noise[k]`` (6, 3) is added and the markers occluded in ``mask[k]`` (6,)
    are NaN.
    """
    in_world = ids[I_IN_WORLD] != 0
    base = ids[I_BASE]
    Rb = xmat[base]
    pb = xpos[base]
    v = np.empty(3)
    Rp = site_xmat[ids[I_PALM]]
    pp = site_xpos[ids[I_PALM]]
    # landmarks (and their soft-tissue offsets on the segments, in the world frame)
    for r in range(3):
        sid = ids[r]
        for j in range(3):
            v[j] = site_xpos[sid, j]
        if ids[I_TISSUE] != 0 and r > 0:
            Rs = site_xmat[sid]
            o = G[G_SHOULDER + r]
            for j in range(3):
                v[j] += Rs[3 * j] * o[0] + Rs[3 * j + 1] * o[1] + Rs[3 * j + 2] * o[2]
        if in_world:
            for j in range(3):
                out[r, j] = v[j]
        else:
            for j in range(3):
                v[j] -= pb[j]
            _to_b(v, Rb, out[r])
    if ids[I_TISSUE] != 0:
        for j in range(3):
            out[0, j] += G[G_SHOULDER, j]
    # the hand cluster placed by the palm pose
    for i in range(3):
        h = G[G_HAND + i]
        for j in range(3):
            x = pp[j] if in_world else pp[j] - pb[j]
            v[j] = x + (Rp[3 * j] * h[0] + Rp[3 * j + 1] * h[1] + Rp[3 * j + 2] * h[2])
        if in_world:
            for j in range(3):
                out[3 + i, j] = v[j]
        else:
            _to_b(v, Rb, out[3 + i])
    acc = 0.0
    for r in range(6):
        for j in range(3):
            acc += out[r, j]
    if not math.isfinite(acc):
        return False
    nk = noise[k]
    mk = mask[k]
    for r in range(6):
        if mk[r]:
            for j in range(3):
                out[r, j] = np.nan
        else:
            for j in range(3):
                out[r, j] += nk[r, j]
    return True


@njit(cache=True, nogil=True)
def emg_emit(
    line: np.ndarray,
    st: np.ndarray,
    cf: np.ndarray,
    w: np.ndarray,
    f: np.ndarray,
    levels: np.ndarray,
    mode: int,
    n: int,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """The next ``n`` samples [V] into ``out`` (n, 2) (columns biceps, triceps).

    The electrodes' amplitudes ``e A`` (levels ``e`` in [0, 1] by ``mode``; ``A`` =
    ``cf[CF_AMP_B]``, ``cf[CF_AMP_T]``; a ramp interpolates the amplitudes,
    ``(1 - (k + 1) / n) A e_start + (k + 1) / n A e_end`` for sample k) go into the delay line
    at ``st[ST_WP]`` (the pending ``st[ST_DELAY]`` samples moved to the front when the line is
    full; the last sample's levels are kept in ``cf[CF_LAST_B]``, ``cf[CF_LAST_T]``); the
    samples are the amplitudes ``st[ST_DELAY]`` samples older times the unit band
    noise ``w`` plus the floor ``f`` (both read at ``st[ST_POS]``, which the caller keeps
    filled), clipped at +- ``cf[CF_RANGE]`` when ``cf[CF_CLIP]`` and the bound
    ``amp_max max|w| + max|f|`` reaches it. Without ``cf[CF_MODULATE]`` only the line and the
    positions are updated (the caller makes the samples from the line). Updates ``st`` and
    ``cf[CF_AMP_MAX]``.
    """
    d = st[ST_DELAY]
    wp = st[ST_WP]
    if wp + n > line.shape[0]:  # move the pending EMD samples to the front
        for r in range(d):
            line[r, 0] = line[wp - d + r, 0]
            line[r, 1] = line[wp - d + r, 1]
        wp = d
    amp_b, amp_t = cf[CF_AMP_B], cf[CF_AMP_T]
    top = cf[CF_AMP_MAX]
    if mode == RAMP:
        ab0, at0 = levels[0, 0] * amp_b, levels[0, 1] * amp_t
        ab1, at1 = levels[1, 0] * amp_b, levels[1, 1] * amp_t
        top = max(top, ab0, at0, ab1, at1)
        for k in range(n):
            wk = (k + 1) / n
            line[wp + k, 0] = (1.0 - wk) * ab0 + wk * ab1
            line[wp + k, 1] = (1.0 - wk) * at0 + wk * at1
    elif mode == HELD:
        ab, at = levels[0, 0] * amp_b, levels[0, 1] * amp_t
        top = max(top, ab, at)
        for k in range(n):
            line[wp + k, 0] = ab
            line[wp + k, 1] = at
    else:
        for k in range(n):
            ab, at = levels[k, 0] * amp_b, levels[k, 1] * amp_t
            line[wp + k, 0] = ab
            line[wp + k, 1] = at
            top = max(top, ab, at)
    cf[CF_AMP_MAX] = top
    last = 0 if mode == HELD else (1 if mode == RAMP else n - 1)
    cf[CF_LAST_B] = levels[last, 0]
    cf[CF_LAST_T] = levels[last, 1]
    st[ST_WP] = wp + n
    i = st[ST_POS]
    st[ST_POS] = i + n
    if cf[CF_MODULATE] == 0.0:
        return
    rp = wp - d
    for k in range(n):
        for c in range(2):
            out[k, c] = line[rp + k, c] * w[i + k, c] + f[i + k, c]
    r = cf[CF_RANGE]
    if cf[CF_CLIP] != 0.0 and top * cf[CF_BOUND_W] + cf[CF_BOUND_F] >= r:
        for k in range(n):
            for c in range(2):
                x = out[k, c]
                out[k, c] = min(max(x, -r), r)


@njit(cache=True, nogil=True)
def emg_follow(
    act: np.ndarray,
    heads: np.ndarray,
    weights: np.ndarray,
    line: np.ndarray,
    st: np.ndarray,
    cf: np.ndarray,
    w: np.ndarray,
    f: np.ndarray,
    n: int,
    out: np.ndarray,
) -> int:  # pragma: no cover - compiled
    """The next ``n`` samples [V] into ``out`` (n, 2), the electrodes' levels ramping from
    those of the last sample (``cf[CF_LAST_B]``, ``cf[CF_LAST_T]``) to the weighted means of
    the heads' activations now: ``e_b = w0 act[h0] + w1 act[h1]``,
    ``e_t = w2 act[h2] + w3 act[h3] + w4 act[h4]`` (``heads`` = addresses in ``act`` of the
    biceps long and short, triceps long, lateral and medial heads; ``weights`` normalized per
    electrode); then :func:`emg_emit` in mode :data:`RAMP`. Returns :data:`BAD_LEVEL` (and
    emits nothing) if a level is outside [0, 1] or NaN.
    """
    eb = weights[0] * act[heads[0]] + weights[1] * act[heads[1]]
    et = weights[2] * act[heads[2]] + weights[3] * act[heads[3]] + weights[4] * act[heads[4]]
    if not (0.0 <= eb <= 1.0 and 0.0 <= et <= 1.0):  # NaN fails every comparison
        return BAD_LEVEL
    levels = np.empty((2, 2))
    levels[0, 0] = cf[CF_LAST_B]
    levels[0, 1] = cf[CF_LAST_T]
    levels[1, 0] = eb
    levels[1, 1] = et
    emg_emit(line, st, cf, w, f, levels, RAMP, n, out)
    return OK
