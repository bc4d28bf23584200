"""Benchmark of the stiffness estimator: one streaming update, the batched path, and the
joint-angle error under marker noise.

Speeds are also given as ratios against a baseline measured in the same run: MuJoCo's bare
``mj_step`` of ``models/human_arm.xml`` (the simulated arm). Goals: one update (markers + EMG
-> K_c) median <= 10 us (issue 2 asked 50 us; the compiled update, 10 us), the batched path
>= 100,000 estimates/s. The EMG work of one 200 Hz tick (processing a block of 7 raw samples at
1400 Hz, then pushing its 3 or 4 outputs to the estimator) is timed too.

Run: ``python benchmarks/bench_estimator.py`` (about 15 s); writes
``benchmarks/results/estimator.json``.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import mujoco
import numpy as np

from teleimp_sim.estimation import (
    JOINT_RANGES_DEG,
    EMGProcessor,
    MarkerFrame,
    MVCNormalization,
    StiffnessEstimator,
    StiffnessModel,
    estimate_batch,
    joint_angles_from_marker_array,
    marker_array_from_joint_angles,
)
from teleimp_sim.resources import resource_path

SEED = 20260
NOISE = 0.5e-3  # m, standard deviation of each marker coordinate
MARGIN_DEG = 10.0  # distance of the noise-test postures from the singular postures


def _postures(rng: np.random.Generator, n: int, margin_deg: float) -> np.ndarray:
    lo, hi = np.deg2rad(np.array(JOINT_RANGES_DEG)).T.copy()
    m = np.deg2rad(margin_deg)
    lo[1] = max(lo[1], m)  # shoulder gimbal lock at theta_2 = 0
    hi[3] = min(hi[3], -m)  # straight elbow at theta_4 = 0
    lo[5], hi[5] = max(lo[5], m), min(hi[5], np.pi - m)  # wrist at theta_6 = 0, pi
    return rng.uniform(lo, hi, (n, 7))


def bench_mj_step(n: int = 20000) -> float:
    """Median wall time of one bare mj_step of the arm model [s]."""
    model = mujoco.MjModel.from_xml_path(str(resource_path("models", "human_arm.xml")))
    data = mujoco.MjData(model)
    data.qpos[:] = np.deg2rad([30.0, 60.0, 60.0, -90.0, -90.0, 90.0, 0.0])
    times = np.empty(n)
    pc = time.perf_counter
    for i in range(n):
        t0 = pc()
        mujoco.mj_step(model, data)
        times[i] = pc() - t0
    return float(np.median(times))


def bench_streaming(model: StiffnessModel, rng: np.random.Generator, n: int = 6000) -> dict:
    """One update = one EMG sample pushed + one marker frame -> estimate (K_c)."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    q0 = np.deg2rad([30.0, 60.0, 60.0, -90.0, -90.0, 90.0, 0.0])
    q1 = np.deg2rad([70.0, 90.0, 80.0, -40.0, -70.0, 110.0, 10.0])
    q = q0 + (q1 - q0) * (0.5 - 0.5 * np.cos(np.pi * s))
    markers = marker_array_from_joint_angles(q, model.kinematics)
    markers += rng.normal(0.0, NOISE, markers.shape)
    frames = [MarkerFrame.from_array(0.005 * (i + 1), markers[i]) for i in range(n)]
    est = StiffnessEstimator(model)
    pc = time.perf_counter
    out = {}
    for label, with_ellipsoid in (("update", False), ("update_with_ellipsoid", True)):
        est.reset()
        times = np.empty(n)
        for i, frame in enumerate(frames):
            t0 = pc()
            est.push_emg(frame.t - 0.001, 0.1, 0.05)
            e = est.push_markers(frame)
            if with_ellipsoid:
                _ = e.ellipsoid
            times[i] = pc() - t0
        times = times[200:]  # warm-up
        out[label] = {"median_s": float(np.median(times)), "p90_s": float(np.percentile(times, 90))}
    return out


def bench_emg_block(rng: np.random.Generator, n: int = 6000) -> dict:
    """One 200 Hz tick's EMG work: EMGProcessor.process of 7 raw samples (1400 Hz), then
    StiffnessEstimator.push_emg_block of its output."""
    fs, k = 1400.0, 7
    raw = rng.standard_normal((k * n, 2)) * 1e-4
    proc = EMGProcessor(fs, normalization=MVCNormalization(2e-4, 2e-4))
    est = StiffnessEstimator(StiffnessModel.default())
    pc = time.perf_counter
    t_proc, t_push = np.empty(n), np.empty(n)
    for i in range(n):
        t0 = pc()
        blk = proc.process(raw[k * i : k * (i + 1)])
        t1 = pc()
        est.push_emg_block(blk.t_first, blk.dt, blk.p, blk.valid)
        t_push[i] = pc() - t1
        t_proc[i] = t1 - t0
    out = {}
    for label, times in (("process_block", t_proc), ("push_emg_block", t_push)):
        times = times[500:]  # warm-up (the 0.3 s settling of the filters included)
        out[label] = {"median_s": float(np.median(times)), "p90_s": float(np.percentile(times, 90))}
    return out


def bench_batch(model: StiffnessModel, rng: np.random.Generator, n: int = 100000) -> dict:
    q = _postures(rng, n, 2.0)
    markers = marker_array_from_joint_angles(q, model.kinematics)
    p = rng.uniform(0.0, 0.5, n)
    out = {}
    for label, kwargs in (("from_markers", {"markers": markers}), ("from_q", {"q": q})):
        best, best_cpu = np.inf, np.inf
        for _ in range(3):
            t0, c0 = time.perf_counter(), time.process_time()
            estimate_batch(model, p_b=p, p_t=0.5 * p, sequence=False, **kwargs)
            best = min(best, time.perf_counter() - t0)
            best_cpu = min(best_cpu, time.process_time() - c0)
        out[label] = {
            "n": n,
            "seconds": best,
            "estimates_per_s": n / best,
            "estimates_per_cpu_s": n / best_cpu,
        }
    return out


def bench_noise(model: StiffnessModel, rng: np.random.Generator, n: int = 20000) -> dict:
    """Joint-angle error of the arm triangle under 0.5 mm marker noise (no q_prev)."""
    kin = model.kinematics
    q = _postures(rng, n, MARGIN_DEG)
    markers = marker_array_from_joint_angles(q, kin)
    noisy = markers + rng.normal(0.0, NOISE, markers.shape)
    q_hat, flags = joint_angles_from_marker_array(noisy, kin, q)
    ok = ~(flags.held | flags.rejected)
    err = np.remainder(q_hat - q + np.pi, 2 * np.pi) - np.pi
    rms = np.sqrt(np.mean(err[ok] ** 2, axis=0))
    K_true = model.K_c(q[ok], 0.1, 0.1)[:, :3, :3]
    K_hat = model.K_c(q_hat[ok], 0.1, 0.1)[:, :3, :3]
    rel = np.linalg.norm(K_hat - K_true, axis=(1, 2)) / np.linalg.norm(K_true, axis=(1, 2))
    return {
        "n": n,
        "noise_m": NOISE,
        "margin_deg": MARGIN_DEG,
        "rms_deg_per_joint": np.rad2deg(rms).tolist(),
        "rms_deg_all": float(np.rad2deg(np.sqrt(np.mean(err[ok] ** 2)))),
        "singular_fraction": float(flags.singular.mean()),
        "K_trans_rel_error_median": float(np.median(rel)),
        "K_trans_rel_error_p90": float(np.percentile(rel, 90)),
    }


def main() -> None:
    rng = np.random.default_rng(SEED)
    model = StiffnessModel.default()
    step = bench_mj_step()
    stream = bench_streaming(model, rng)
    emg = bench_emg_block(np.random.default_rng(SEED + 1))  # its own stream: the rest unchanged
    stream |= {"emg_" + k: v for k, v in emg.items()}
    batch = bench_batch(model, rng)
    noise = bench_noise(model, rng)
    for v in stream.values():
        v["ratio_to_mj_step"] = v["median_s"] / step
    for v in batch.values():
        v["per_estimate_ratio_to_mj_step"] = (v["seconds"] / v["n"]) / step
    result = {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cpu_count": os.cpu_count(),
        "load_average_1min_at_end": os.getloadavg()[0],
        "python": platform.python_version(),
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "baseline_mj_step_median_s": step,
        "streaming": stream,
        "batch": batch,
        "noise": noise,
        "goals": {"update_median_s": 10e-6, "batch_estimates_per_s": 1e5},
    }
    load = result["load_average_1min_at_end"]
    print(f"load average (1 min): {load:.2f} on {os.cpu_count()} CPUs")
    print(f"{'quantity':42s} {'value':>14s} {'ratio to mj_step':>18s}")
    print(f"{'mj_step of human_arm.xml (baseline)':42s} {step * 1e6:11.2f} us {1.0:18.2f}")
    for k, v in stream.items():
        print(
            f"{'streaming ' + k + ' median':42s} {v['median_s'] * 1e6:11.2f} us "
            f"{v['ratio_to_mj_step']:18.2f}"
        )
    for k, v in batch.items():
        print(
            f"{'batch ' + k:42s} {v['estimates_per_s']:9.0f} est/s "
            f"{v['per_estimate_ratio_to_mj_step']:18.2f}"
        )
    per_joint = ", ".join(f"{x:.3f}" for x in noise["rms_deg_per_joint"])
    print(f"{'joint-angle RMS, 0.5 mm noise [deg]':42s} {noise['rms_deg_all']:14.3f}")
    print(f"{'  per joint [deg]':42s} {per_joint}")
    k_err = noise["K_trans_rel_error_median"]
    print(f"{'  K_c translational rel. error, median':42s} {k_err:14.4f}")
    out = Path(__file__).resolve().parent / "results" / "estimator.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
