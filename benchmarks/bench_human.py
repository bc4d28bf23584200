"""Cost of the simulated subject (muscles, CNS, sensors) per physics tick, against bare steps.

Measured in one run, interleaved, best of many short repetitions (the machine is shared), at
the loop's rates: physics 1400 Hz stepped in blocks of 7 ticks (``mj_step(nstep=7)``), the CNS,
markers and EMG synthesis once per 200 Hz tick. Items:

* ``skeleton_bare``: ``models/human_arm.xml`` (the Table I skeleton, no muscles), bare steps;
* ``muscled_bare``: the muscled arm (21 units on MuJoCo tendons), constant excitations holding
  a posture, bare steps: the cost of the arm's own physics;
* ``cns_still`` / ``cns_moving``: the muscled arm driven by the CNS (reflex on, defaults),
  intent held / moving along a 5 cm circle in 4 s (a posture solve at 25 Hz);
* ``subject_moving``: ``cns_moving`` plus the subject's sensors as the closed loop runs them
  (``MarkerSynth.frame_from_data`` at 200 Hz; ``EMGSynth.ramp`` blocks of 7 samples at
  1400 Hz, the electrodes' activations ramping from the last block's to the muscles' now);
* ``subject_moving_fast``: the same work through the one-call entry points: ``CNS.drive``
  (proprioception, update and apply_command in one) and ``EMGSynth.follow`` (levels and
  ramp in one).

Ratios: ``added_over_muscled`` = item / muscled_bare - 1 (what the CNS and sensors add to the
arm's own step, the issue's 50 % budget), and ``added_over_skeleton`` = item / skeleton_bare - 1
(what the muscles too add). Prints a table and writes ``benchmarks/results/human.json``.
Run: ``python benchmarks/bench_human.py``.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import mujoco
import numpy as np

from teleimp_sim.human import (
    BICEPS,
    CNS,
    TRICEPS,
    Intent,
    apply_command,
    human_model,
    ik,
    proprioception,
    set_rest_state,
)
from teleimp_sim.human.emg import EMGSynth
from teleimp_sim.human.markers import MarkerSynth, MarkerTruthReader
from teleimp_sim.math.rotations import mat_to_quat
from teleimp_sim.resources import resource_path

UPDATES = 400  # 2 s at 200 Hz per repetition
REPEATS = 25
DIVISOR = 7  # physics ticks per CNS tick
Q0 = np.deg2rad([30.0, 60.0, 80.0, -80.0, -90.0, 90.0, 0.0])


def _intents(lengths: ik.ArmLengths, moving: bool) -> list[Intent]:
    f = ik.forward(Q0, lengths)
    quat, sw = mat_to_quat(f["R7"]), ik.swivel_angle(f["elbow"], f["wrist"])
    w = 2 * np.pi * 0.25
    out = []
    for k in range(UPDATES):
        t = k / 200.0 if moving else 0.0
        dp = np.array([0.05 * np.sin(w * t), 0.05 * (1 - np.cos(w * t)), 0.0])
        out.append(Intent(f["palm"] + dp, quat, sw, 0.1))
    return out


class Items:
    """The benchmarked loops, each a callable that runs UPDATES CNS ticks from a fixed state."""

    def __init__(self) -> None:
        self.skel = mujoco.MjModel.from_xml_path(str(resource_path("models", "human_arm.xml")))
        self.skel_data = mujoco.MjData(self.skel)
        self.model, self.index = human_model("male_average")
        self.data = mujoco.MjData(self.model)
        self.cns = CNS(self.model, self.index)
        self.moving = _intents(self.cns.lengths, True)
        self.still = _intents(self.cns.lengths, False)
        self.rest = self.cns.equilibrium(self.still[0])
        set_rest_state(self.model, self.data, self.rest, self.index)
        mujoco.mj_forward(self.model, self.data)
        self.state0 = (self.data.qpos.copy(), self.data.act.copy(), self.data.ctrl.copy())
        self.reader = MarkerTruthReader(self.model)
        rng = np.random.default_rng(0)
        self.markers = MarkerSynth(rng)
        self.emg = EMGSynth(rng)
        names = self.index.muscle_names
        act = self.index.act_adr
        self.bic = [int(act[names.index(n)]) for n in BICEPS]
        self.tri = [int(act[names.index(n)]) for n in TRICEPS]
        self.heads = np.array(self.bic + self.tri, dtype=np.int64)

    def _reset(self) -> None:
        d = self.data
        d.qpos[:], d.act[:], d.ctrl[:] = self.state0
        d.qvel[:] = 0.0
        d.time = 0.0
        apply_command(self.model, d, self.rest, self.index)
        self.cns.equilibrium(self.still[0])
        self.markers.reset()
        self.markers._t_last = -np.inf

    def skeleton_bare(self) -> None:
        self.skel_data.qpos[:] = Q0
        self.skel_data.qvel[:] = 0.0
        for _ in range(UPDATES):
            mujoco.mj_step(self.skel, self.skel_data, nstep=DIVISOR)

    def muscled_bare(self) -> None:
        self._reset()
        for _ in range(UPDATES):
            mujoco.mj_step(self.model, self.data, nstep=DIVISOR)

    def _levels(self) -> tuple[float, float]:
        act = self.data.act.tolist()
        return self.emg.levels([act[i] for i in self.bic], [act[i] for i in self.tri])

    def _driven(self, intents: list[Intent], sensors: bool) -> None:
        self._reset()
        m, d, ix, cns = self.model, self.data, self.index, self.cns
        level = self._levels()
        for k, intent in enumerate(intents):
            t = k / 200.0
            apply_command(m, d, cns.update(t, intent, proprioception(d, ix)), ix)
            if sensors:
                self.markers.frame_from_data(t + 1e-9, self.reader, d)
                new = self._levels()
                self.emg.ramp(level, new, DIVISOR)
                level = new
            mujoco.mj_step(m, d, nstep=DIVISOR)

    def _driven_fast(self, intents: list[Intent]) -> None:
        self._reset()
        m, d, cns, heads = self.model, self.data, self.cns, self.heads
        for k, intent in enumerate(intents):
            t = k / 200.0
            cns.drive(t, intent, m, d)
            self.markers.frame_from_data(t + 1e-9, self.reader, d)
            self.emg.follow(d.act, heads, DIVISOR)
            mujoco.mj_step(m, d, nstep=DIVISOR)

    def cns_still(self) -> None:
        self._driven(self.still, sensors=False)

    def cns_moving(self) -> None:
        self._driven(self.moving, sensors=False)

    def subject_moving(self) -> None:
        self._driven(self.moving, sensors=True)

    def subject_moving_fast(self) -> None:
        self._driven_fast(self.moving)


def main() -> None:
    items = Items()
    names = [
        "skeleton_bare",
        "muscled_bare",
        "cns_still",
        "cns_moving",
        "subject_moving",
        "subject_moving_fast",
    ]
    best = dict.fromkeys(names, np.inf)
    for _ in range(REPEATS):
        for name in names:
            fn = getattr(items, name)
            t0 = time.perf_counter()
            fn()
            dt = (time.perf_counter() - t0) / (UPDATES * DIVISOR) * 1e6
            best[name] = min(best[name], dt)
    over_muscled = {n: best[n] / best["muscled_bare"] - 1.0 for n in names}
    over_skeleton = {n: best[n] / best["skeleton_bare"] - 1.0 for n in names}
    print(f"{'item':20s} {'us/tick':>9s} {'+% muscled':>11s} {'+% skeleton':>12s}")
    for n in names:
        print(
            f"{n:20s} {best[n]:9.2f} {100 * over_muscled[n]:10.0f}% {100 * over_skeleton[n]:11.0f}%"
        )
    solves = items.cns.n_solves
    out = {
        "machine": platform.machine(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "updates_per_repeat": UPDATES,
        "repeats": REPEATS,
        "physics_ticks_per_cns_tick": DIVISOR,
        "per_physics_tick_us": best,
        "added_over_muscled_bare": over_muscled,
        "added_over_skeleton_bare": over_skeleton,
        "goal_added_over_muscled_bare": 0.5,
        "posture_solves_total": solves,
    }
    path = Path(__file__).parent / "results" / "human.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
