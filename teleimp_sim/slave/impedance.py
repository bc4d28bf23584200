"""Cartesian impedance controller of the slave with a full 6x6 stiffness.

Every physics tick::

    tau = J^T [K e + D (v_d - v) + F_ff] + N^T tau_0 + tau_limits + c(q, dq) + g(q)

with ``e = (p_d - p, log(R_d R^T))`` (the quaternion log map: the rotation vector taking the
current orientation onto the target, in the base frame), ``v = J dq``, the damping ``D`` from
the double diagonalization of (K, Lambda) (:mod:`teleimp_sim.slave.damping`), the dynamically
consistent nullspace projector ``N^T = I - J^T J#^T`` with ``J# = M^-1 J^T Lambda`` and the
posture task ``tau_0 = -K_n (q - q_n) - D_n dq`` (Khatib 1987), joint-limit and velocity-limit
torques (:mod:`teleimp_sim.slave.limits`), and Coriolis and gravity compensation.

The commanded K is clipped per eigen-direction to the robot's range, projected to SPD when it
is not (flagged), and approached at a bounded rate along the straight line from the current
K; every step of that line is paid for by the energy tank (:mod:`teleimp_sim.slave.passivity`),
which slows it when it runs dry. The torque is then rate limited and saturated.

What is exact every tick and what is redesigned. The law reads the state every tick: the pose
error, the twist ``J dq``, the Jacobian ``J`` and the bias torques ``c + g`` are those of the
tick. The quantities that depend on the posture only slowly -- the Cartesian inertia
``Lambda = (J M^-1 J^T)^-1``, the dynamically consistent inverse, the nullspace projector
``N^T`` and the damping D -- are redesigned together, at the current posture and K, when the
joints moved by more than ``damping_posture_tol`` (Euclidean norm over the joints, 0.01 rad by
default) or K by more than ``damping_update_tol`` (relative, Frobenius) since the last design.
At the posture tolerance, Lambda and N^T are off by about 1 % (D's modes by less than that),
and the nullspace torque leaks into the task space by about 1 % of itself (a fraction of a
newton at the tool); the loop's slave moves its joints by a few milliradians per reference
tick, so the design is redone every few reference ticks in motion and not at all at rest.

The controller is a function of the joint state, the reference and its own small state; it
never steps the simulation and never writes ``MjData``. Two ways in:

* ``controller(data, ref)`` / :meth:`~CartesianImpedanceController.compute` ``(q, dq, ref)``:
  kinematics and dynamics from pinocchio, built from the same MJCF as the physics
  (:mod:`teleimp_sim.slave.dynamics`), so it is correct however the caller steps;
* :meth:`~CartesianImpedanceController.torque` ``(state, ref)`` with a
  :class:`~teleimp_sim.slave.dynamics.MujocoSlaveState`: MuJoCo's own kinematics, bias and
  gravity forces and inverse inertia of the current forward pass (the loop calls
  ``mj_step1`` before the controller and ``mj_step2`` after it), which saves recomputing them
  (and includes any part a task adds to the tool); it returns the torque alone
  (:meth:`~CartesianImpedanceController.apply` writes it into ``ctrl`` instead) and
  :meth:`~CartesianImpedanceController.output` gives the full output of the last tick.

Speed. The law of one tick, the kinematics read from MuJoCo, a new reference and the redesign
are compiled with numba (:mod:`teleimp_sim.slave._law`, one implementation for both ways in);
on MuJoCo's state a tick is one compiled call.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import NDArray

from teleimp_sim.errors import ControllerError
from teleimp_sim.slave import _law
from teleimp_sim.slave._law import design, mujoco_tick, new_reference, workspace_tick
from teleimp_sim.slave.config import ImpedanceConfig, ImpedanceReference
from teleimp_sim.slave.dynamics import MujocoSlaveState, SlaveDynamics
from teleimp_sim.slave.index import SlaveIndex
from teleimp_sim.slave.limits import CLIP_FLOOR, clip_stiffness, stiffness_metric
from teleimp_sim.slave.model import N_JOINTS

FloatArray = NDArray[np.float64]
_SINGULAR_EPS = 1e-8  # relative regularization of Lambda^-1 at singular postures
_vdot = np.vdot


class ImpedanceOutput(NamedTuple):
    """One evaluation of the controller (base frame, translation first).

    Attributes:
        tau: joint torques to apply [N m].
        K: stiffness applied this tick [N/m, N/rad, N m/rad].
        D: damping applied this tick [N s/m, N s, N m s/rad].
        error: pose error ``(p_d - p, log(R_d R^T))`` [m, rad].
        wrench: Cartesian wrench commanded at the site [N, N m].
        position: position of the controlled site [m].
        rotation: rotation matrix of the controlled site.
        twist: twist of the controlled site [m/s, rad/s].
        tank_energy: energy tank level after this tick [J] (nan without a tank).
        spring_energy: ``0.5 e^T K e`` plus the joint-limit springs' energy [J].
        projected: the commanded K was not SPD (or not symmetric) and was projected.
        clipped: the commanded K exceeded the range in some eigen-direction and was clipped.
        rate_limited: K is still on its way to the commanded one (stiffness rate limit).
        tank_limited: the tank slowed the stiffness change or scaled the nullspace torque.
        torque_saturated: some joint torque hit its limit.
        torque_rate_limited: some joint torque hit its rate limit.
        joint_limit_active: some joint is inside the joint-limit avoidance zone.
        velocity_limit_active: some joint is braked for exceeding its velocity threshold.
        damping_updated: the damping was redesigned this tick.
    """

    tau: FloatArray
    K: FloatArray
    D: FloatArray
    error: FloatArray
    wrench: FloatArray
    position: FloatArray
    rotation: FloatArray
    twist: FloatArray
    tank_energy: float
    spring_energy: float
    projected: bool
    clipped: bool
    rate_limited: bool
    tank_limited: bool
    torque_saturated: bool
    torque_rate_limited: bool
    joint_limit_active: bool
    velocity_limit_active: bool
    damping_updated: bool


class CartesianImpedanceController:
    """Full-matrix Cartesian impedance controller with inertia-aware damping and a tank.

    Args:
        index: where the slave lives in the simulated model (limits, time step, gravity).
        config: controller parameters.
        xml: MJCF text of the standalone slave the scene was built from (default: the
            default slave); its pinocchio model gives the kinematics and dynamics.

    Attributes:
        events: counts of ticks with each reported event since the last reset
            (``tank_limited``, ``projected``, ``clipped``, ``rate_limited``,
            ``torque_saturated``, ``torque_rate_limited``, ``joint_limit_active``,
            ``velocity_limit_active``, ``damping_updated``).
    """

    def __init__(
        self,
        index: SlaveIndex,
        config: ImpedanceConfig | None = None,
        *,
        xml: str | None = None,
    ):
        self.index = index
        self.config = cfg = config if config is not None else ImpedanceConfig()
        self.dt = index.timestep
        self.dynamics = SlaveDynamics(xml, site=cfg.site, gravity_base=index.gravity_base)
        tau_max = index.torque_limit
        margin = cfg.joint_limit_margin
        k_jl = (
            0.5 * tau_max / margin
            if cfg.joint_limit_stiffness is None
            else np.full(N_JOINTS, cfg.joint_limit_stiffness)
        )
        d_jl = 0.1 * k_jl if cfg.joint_limit_damping is None else cfg.joint_limit_damping
        v_max = index.velocity_limit
        d_vl = (
            0.25 * tau_max / (0.1 * v_max)
            if cfg.velocity_limit_damping is None
            else np.full(N_JOINTS, cfg.velocity_limit_damping)
        )
        lower, upper = index.joint_range[:, 0], index.joint_range[:, 1]
        # the compiled law's state: views of one workspace (_law.LAYOUT), slots named in _law
        self._ws = np.zeros(_law.WORKSPACE_SIZE)
        views = _law.workspace_views(self._ws)
        lim = views["lim"]
        lim[_law.L_LOWER], lim[_law.L_UPPER] = lower, upper
        lim[_law.L_K_JL], lim[_law.L_D_JL] = k_jl, d_jl
        lim[_law.L_V_MAX], lim[_law.L_D_VL] = v_max, d_vl
        lim[_law.L_TAU_MAX] = tau_max
        lim[_law.L_MAX_STEP] = cfg.torque_rate_limit * self.dt
        lim[_law.L_MID] = 0.5 * (lower + upper)
        lim[_law.L_SAFE_Q] = 0.5 * (upper - lower) - margin
        lim[_law.L_SAFE_DQ] = cfg.velocity_limit_fraction * v_max
        self._lim = lim
        tank = cfg.tank
        cf = views["cf"]
        cf[_law.C_DT] = self.dt
        cf[_law.C_POSTURE_TOL2] = cfg.damping_posture_tol**2
        cf[_law.C_HAS_TANK] = tank is not None
        if tank is not None:
            cf[_law.C_EFFICIENCY] = tank.efficiency
            cf[_law.C_TANK_MIN] = tank.minimum
            cf[_law.C_TANK_MAX] = tank.maximum
        cf[_law.C_CORIOLIS] = cfg.coriolis_compensation
        cf[_law.C_MARGIN] = margin
        cf[_law.C_VL_FRACTION] = cfg.velocity_limit_fraction
        self._cf = cf
        self._gravity = not cfg.coriolis_compensation or tank is not None
        # u = [e; J dq; 1], the law's input vector (e and the twist are views)
        self._u = views["u"]
        self._u[12] = 1.0
        self._e = self._u[:6]
        self._tw = self._u[6:12]
        self._w = views["w"]
        self._tau = views["tau"]
        self._st = views["st"]
        # K, the start and direction of the rate-limited line, the K of the last design
        self._Ks = views["Ks"]
        self._K_view = self._Ks[_law.K_NOW]
        self._ref_vec = views["ref_vec"]  # [p_d; v_d; F_ff] of the current reference
        self._R_d = views["R_d"]
        # [w; D (v_d - v)] = M12 [e; v; 1] and tau_null = G [q; dq; 1]
        self._M12 = views["M12"]
        self._G = views["G"]
        self._kin = tuple(views[k] for k in ("q", "dq", "p", "R", "J", "nle", "g"))
        self._D = np.zeros((6, 6))
        self._Lam = np.eye(6)
        self._P = np.eye(N_JOINTS)  # nullspace projector N^T of the last design
        self._gains = np.array(
            [
                cfg.damping_ratio,
                cfg.nullspace_stiffness,
                cfg.nullspace_damping,
                _SINGULAR_EPS,
                cfg.damping_update_tol,
            ]
        )
        self._ss = stiffness_metric(cfg.max_translational_stiffness, cfg.max_rotational_stiffness)
        self._rate = stiffness_metric(cfg.stiffness_rate_trans, cfg.stiffness_rate_rot)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the small state: stiffness history, damping, tank, posture target, events."""
        self._ref: ImpedanceReference | None = None
        self._has_K = False
        self._Ks[:] = 0.0
        st = self._st
        st[:] = 0.0
        st[_law.S_SIGMA] = st[_law.S_DSIGMA] = 1.0
        st[_law.S_KTOL2] = 1.0
        st[_law.S_VD_ZERO] = 1.0
        self._R_d[:] = np.eye(3)
        self._cmd_flags = (False, False)
        self._D[:] = 0.0
        self._lim[_law.L_Q_AT_D] = 0.0
        self._Lam[:] = np.eye(6)
        self._P[:] = np.eye(N_JOINTS)
        self._q_null: FloatArray | None = None
        self._kn_qn = np.zeros(N_JOINTS)
        self._M12[:] = 0.0
        self._G[:] = 0.0
        self._tau[:] = 0.0
        self._last: tuple | None = None
        tank = self.config.tank
        self.tank_energy = tank.initial if tank is not None else float("nan")
        self.events = dict.fromkeys(
            (
                "projected",
                "clipped",
                "rate_limited",
                "tank_limited",
                "torque_saturated",
                "torque_rate_limited",
                "joint_limit_active",
                "velocity_limit_active",
                "damping_updated",
            ),
            0,
        )

    @property
    def stiffness(self) -> FloatArray | None:
        """The stiffness applied at the last tick [N/m, N/rad, N m/rad] (None before any)."""
        return self._K_view.copy() if self._has_K else None

    @property
    def tank_energy(self) -> float:
        """The energy tank's level [J] (nan without a tank)."""
        return float(self._st[_law.S_TANK]) if self.config.tank is not None else float("nan")

    @tank_energy.setter
    def tank_energy(self, value: float) -> None:
        self._st[_law.S_TANK] = value

    def set_posture(self, q_null: FloatArray) -> None:
        """Set the nullspace posture target [rad]."""
        self._q_null = np.array(q_null, dtype=float)
        self._kn_qn = self.config.nullspace_stiffness * self._q_null
        self._G[:, -1] = self._P.dot(self._kn_qn)

    # -------------------------------------------------------------- reference
    def _new_reference(self, ref: ImpedanceReference) -> None:
        """Take ``ref`` (compiled: :func:`_law.new_reference`; Python only to clip a command
        outside the range, with its eigendecomposition)."""
        if ref.q_null is not None:
            self.set_posture(ref.q_null)
        args = (
            self._ss, CLIP_FLOOR, self._rate, ref.quat, ref.position, ref.velocity, ref.wrench,
            self._Ks, self._M12, self._D, self._R_d, self._ref_vec, self._st, self._cf,
            self._has_K,
        )  # fmt: skip
        code = new_reference(ref.K, False, *args)
        if code == _law.REF_NEEDS_CLIP:
            cfg = self.config
            cmd = clip_stiffness(
                ref.K, cfg.max_translational_stiffness, cfg.max_rotational_stiffness, CLIP_FLOOR
            )
            self._cmd_flags = (cmd.projected, cmd.clipped)
            code = new_reference(cmd.K, True, *args)
        else:
            self._cmd_flags = (False, False)
        if code == _law.REF_NOT_FINITE:
            raise ControllerError(
                "reference position, orientation, twist, wrench or K is not finite (or the "
                "quaternion is not unit)"
            )
        self._has_K = True
        self._ref = ref

    # ---------------------------------------------------------------- designs
    def _redesign(self, q: FloatArray, J: FloatArray, Minv: FloatArray) -> None:
        """Lambda, the dynamically consistent inverse, the nullspace projector and the damping
        at posture q with the K of the last tick (compiled: :func:`_law.design`)."""
        ok = design(
            Minv, J, q, self._kn_qn, self._gains, self._Lam, self._P, self._G, self._M12,
            self._D, self._Ks, self._lim, self._ref_vec, self._st,
        )  # fmt: skip
        if not ok:
            raise ControllerError("the Cartesian inertia Lambda is not positive definite")

    # ------------------------------------------------------------- evaluation
    def __call__(self, data: mujoco.MjData, ref: ImpedanceReference) -> ImpedanceOutput:
        """Evaluate on the slave's state in ``data`` (read only) for reference ``ref``."""
        idx = self.index
        return self.compute(data.qpos[idx.qpos], data.qvel[idx.dof], ref)

    def compute(self, q: FloatArray, dq: FloatArray, ref: ImpedanceReference) -> ImpedanceOutput:
        """Joint torques for joint positions ``q`` [rad] and velocities ``dq`` [rad/s].

        Call once per physics tick: the rate limits and the tank integrate over the model's
        time step. Kinematics and dynamics come from pinocchio.
        """
        dyn = self.dynamics
        q = np.ascontiguousarray(q, dtype=float)
        dq = np.ascontiguousarray(dq, dtype=float)
        dyn.update_kinematics(q, dq, gravity=self._gravity)
        kq, kdq, kp, kR, kJ, knle, kg = self._kin
        kq[:], kdq[:], kp[:], kR[:], kJ[:], knle[:] = q, dq, dyn.p, dyn.R, dyn.J, dyn.nle
        kg[:] = dyn.g if self._gravity else 0.0
        self._run(ref, None, None)
        return self.output()

    def torque(self, state: MujocoSlaveState, ref: ImpedanceReference) -> FloatArray:
        """Joint torques [N m] from MuJoCo's kinematics of the current forward pass.

        ``state`` must read the data whose position and velocity stages were computed for its
        current ``qpos``/``qvel`` (after ``mj_step1`` or ``mj_forward``); call once per
        physics tick, like :meth:`compute`. :meth:`output` gives the rest of the evaluation.
        The returned array is the controller's own buffer, overwritten at the next tick:
        copy it to keep it.
        """
        return self._run(ref, state, state.tick_tables)

    def apply(self, state: MujocoSlaveState, ref: ImpedanceReference) -> None:
        """:meth:`torque`, written straight into the slave's ``ctrl`` of ``state``'s data
        (one compiled call per tick; the closed loop's way in)."""
        self._run(ref, state, state.apply_tables)

    def _run(
        self, ref: ImpedanceReference, state: MujocoSlaveState | None, tables: tuple | None
    ) -> FloatArray:
        """The control law of one tick (see the module docstring); returns the torque.

        The law itself is compiled (:mod:`teleimp_sim.slave._law`): on MuJoCo's data
        (``state`` and its ``tables``) one call reads the kinematics and writes ``ctrl``; with
        ``state`` None the kinematics are already in the workspace (pinocchio's). Here are a
        new reference and the redesign when the law asks for one.
        """
        if ref is not self._ref:
            self._new_reference(ref)
        if self._q_null is None:
            self.set_posture(state.q if state is not None else self._kin[0])
        ws = self._ws
        status = workspace_tick(ws, True) if tables is None else mujoco_tick(ws, *tables, True)
        damping_updated = status == _law.NEEDS_DESIGN
        if damping_updated:
            # redesign at this posture with the K of the last tick, then the law again
            q, J = self._kin[0], self._kin[4]
            Minv = (
                state.inverse_inertia() if state is not None else self.dynamics.inverse_inertia(q)
            )
            self._redesign(q, J, Minv)
            status = (
                workspace_tick(ws, False) if tables is None else mujoco_tick(ws, *tables, False)
            )
        self._last = (status, damping_updated)
        self._count_events(status, damping_updated)
        return self._tau

    def output(self) -> ImpedanceOutput:
        """The full output of the last evaluation (copies; valid until the next tick)."""
        if self._last is None:
            raise RuntimeError("the controller has not been evaluated since its reset")
        status, upd = self._last
        p, R = self._kin[2], self._kin[3]
        e = self._e.copy()
        K = self._K_view.copy()
        projected, clipped = self._cmd_flags
        st = self._st
        return ImpedanceOutput(
            self._tau.copy(),
            K,
            self._D.copy(),
            e,
            self._w.copy(),
            np.array(p),
            np.array(R),
            self._tw.copy(),
            self.tank_energy,
            0.5 * float(e.dot(K.dot(e))) + float(st[_law.S_EJL]),
            projected,
            clipped,
            bool(st[_law.S_SIGMA] < 1.0),
            bool(status & _law.TANK_LIMITED),
            bool(status & _law.SATURATED),
            bool(status & _law.TORQUE_RATE_LIMITED),
            bool(status & _law.JOINT_LIMIT_ACTIVE),
            bool(status & _law.VELOCITY_LIMIT_ACTIVE),
            upd,
        )

    def _count_events(self, status: int, damping_updated: bool) -> None:
        projected, clipped = self._cmd_flags
        rate_limited = self._st[_law.S_SIGMA] < 1.0
        if status or projected or clipped or rate_limited or damping_updated:
            ev = self.events
            ev["projected"] += projected
            ev["clipped"] += clipped
            ev["rate_limited"] += bool(rate_limited)
            if status:
                ev["tank_limited"] += bool(status & _law.TANK_LIMITED)
                ev["torque_saturated"] += bool(status & _law.SATURATED)
                ev["torque_rate_limited"] += bool(status & _law.TORQUE_RATE_LIMITED)
                ev["joint_limit_active"] += bool(status & _law.JOINT_LIMIT_ACTIVE)
                ev["velocity_limit_active"] += bool(status & _law.VELOCITY_LIMIT_ACTIVE)
            ev["damping_updated"] += damping_updated
