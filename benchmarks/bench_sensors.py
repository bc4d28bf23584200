"""Cost of the simulated subject's sensors per physics tick, against MuJoCo's bare step.

Measured in one run, at the loop's rates (physics 1400 Hz, markers 200 Hz, EMG synthesized and
processed once per 200 Hz reference tick in blocks of 7 samples, output at 700 Hz):

* the baseline: a bare ``mj_step`` of ``models/human_arm.xml`` (and, for information, of
  ``models/human_arm_muscled.xml`` when it exists);
* markers: ``MarkerSynth.frame_from_data`` (reads the sites, 2 % burst dropouts), every
  7 ticks;
* EMG synthesis: ``EMGSynth.block`` of 7 samples, every 7 ticks; and as the closed loop makes
  it, the electrodes' levels of the heads' activations (``EMGSynth.levels``) ramped over the
  block (``EMGSynth.ramp``), or both in one call (``EMGSynth.follow``);
* EMG processing: ``EMGProcessor.process`` of that block, every 7 ticks;
* the same EMG pair called less often (blocks of 14 and 28 samples), to show how the cost
  depends on the call rate.

Each figure is the best of many short repetitions, all items interleaved in every round so
that the baseline and the components see the same load of the shared machine; expressed per
physics tick and as a ratio to the bare step measured in the same run. Prints a table and writes
``benchmarks/results/sensors.json``. Run: ``python benchmarks/bench_sensors.py``.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import mujoco
import numpy as np

from teleimp_sim.errors import ResourceNotFound
from teleimp_sim.estimation.emg_processing import EMGProcessor
from teleimp_sim.human.emg import EMGSynth
from teleimp_sim.human.markers import MarkerConfig, MarkerSynth, MarkerTruthReader
from teleimp_sim.resources import resource_path

TICKS = 2800  # 2 s of physics at 1400 Hz per repetition
REPEATS = 25  # short repetitions, best of many: the machine is shared
DIVISOR = 7  # physics ticks per 200 Hz tick
Q0 = np.deg2rad([60.0, 40.0, 90.0, -70.0, -90.0, 90.0, 0.0])


def _stepper(path: Path):
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    data.qpos[: len(Q0)] = Q0
    mujoco.mj_forward(model, data)

    def run() -> None:
        for _ in range(TICKS):
            mujoco.mj_step(model, data)

    return run


def _interleaved_best(items: dict) -> dict[str, float]:
    """Best time of each ``fn`` over REPEATS rounds, the items interleaved in every round so
    that the baseline and the components see the same machine load [us per physics tick]."""
    best = dict.fromkeys(items, np.inf)
    for _ in range(REPEATS):
        for name, fn in items.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return {k: v / TICKS * 1e6 for k, v in best.items()}


def main() -> dict:
    arm_path = resource_path("models", "human_arm.xml")
    model = mujoco.MjModel.from_xml_path(str(arm_path))
    data = mujoco.MjData(model)
    data.qpos[:] = Q0
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(0)
    reader = MarkerTruthReader(model)
    markers = MarkerSynth(rng, MarkerConfig(dropout_prob=0.02))
    synth = EMGSynth(rng)
    proc = EMGProcessor(1400.0)
    proc.calibrate_mvc(*synth.mvc_recordings())
    heads_b, heads_t = np.array([0.3, 0.25]), np.array([0.2, 0.2, 0.1])
    n_ref = TICKS // DIVISOR
    clock = [0.0]

    def run_markers() -> None:
        for _ in range(n_ref):
            clock[0] += 1.0 / 200.0
            markers.frame_from_data(clock[0], reader, data)

    def run_synth(block: int = DIVISOR) -> None:
        for _ in range(TICKS // block):
            synth.block(heads_b, heads_t, block)

    act = np.zeros(21)  # the muscles' activations, heads at the addresses `heads`
    heads = np.array([0, 1, 2, 3, 4], dtype=np.int64)

    def run_ramp() -> None:
        level = synth.last_levels
        for k in range(n_ref):
            act[:5] = (0.3, 0.25, 0.2, 0.2, 0.1) if k % 2 else (0.31, 0.26, 0.21, 0.19, 0.11)
            a = act.tolist()
            new = synth.levels([a[0], a[1]], [a[2], a[3], a[4]])
            synth.ramp(level, new, DIVISOR)
            level = new

    def run_follow() -> None:
        for k in range(n_ref):
            act[:5] = (0.3, 0.25, 0.2, 0.2, 0.1) if k % 2 else (0.31, 0.26, 0.21, 0.19, 0.11)
            synth.follow(act, heads, DIVISOR)

    raws = {k: synth.block(heads_b, heads_t, k) for k in (7, 14, 28)}

    def run_process(block: int = DIVISOR) -> None:
        raw = raws[block]
        for _ in range(TICKS // block):
            proc.process(raw)

    def run_all() -> None:
        for _ in range(n_ref):
            clock[0] += 1.0 / 200.0
            markers.frame_from_data(clock[0], reader, data)
            proc.process(synth.block(heads_b, heads_t, DIVISOR))

    run_all()  # warm the caches (lifted matrices, noise buffers)
    items = {
        "bare_mj_step": _stepper(arm_path),
        "markers_200hz": run_markers,
        "emg_synthesis_7": run_synth,
        "emg_ramp_7": run_ramp,
        "emg_follow_7": run_follow,
        "emg_processing_7": run_process,
        "all_sensors_7": run_all,
        "emg_synthesis_14": lambda: run_synth(14),
        "emg_processing_14": lambda: run_process(14),
        "emg_synthesis_28": lambda: run_synth(28),
        "emg_processing_28": lambda: run_process(28),
    }
    try:
        items["bare_mj_step_muscled"] = _stepper(resource_path("models", "human_arm_muscled.xml"))
    except (ResourceNotFound, ValueError):
        pass
    per_tick = _interleaved_best(items)
    base = per_tick.pop("bare_mj_step")
    muscled = per_tick.pop("bare_mj_step_muscled", None)
    result = {
        "machine": platform.machine(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "ticks": TICKS,
        "repeats": REPEATS,
        "bare_mj_step_us": base,
        "per_physics_tick_us": per_tick,
        "ratio_to_bare_step": {k: v / base for k, v in per_tick.items()},
        "goal_ratio_all_sensors": 0.15,
    }
    if muscled is not None:
        result["bare_mj_step_muscled_us"] = muscled
        result["ratio_all_sensors_to_muscled_step"] = per_tick["all_sensors_7"] / muscled
    return result


def _print(result: dict) -> None:
    base = result["bare_mj_step_us"]
    print(f"bare mj_step of models/human_arm.xml: {base:.2f} us per tick")
    if "bare_mj_step_muscled_us" in result:
        muscled = result["bare_mj_step_muscled_us"]
        print(f"bare mj_step of models/human_arm_muscled.xml: {muscled:.2f} us")
    print(f"{'component (calls per 200 Hz tick)':40s} {'us/tick':>8s} {'x bare step':>12s}")
    for k, v in result["per_physics_tick_us"].items():
        print(f"{k:40s} {v:8.3f} {v / base:12.3f}")
    if "ratio_all_sensors_to_muscled_step" in result:
        print(f"all sensors / muscled step: {result['ratio_all_sensors_to_muscled_step']:.3f}")


if __name__ == "__main__":
    res = main()
    _print(res)
    out = Path(__file__).resolve().parent / "results" / "sensors.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(f"wrote {out}")
