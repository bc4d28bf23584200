"""Rigid-body dynamics of the slave from pinocchio, built from the same MJCF as the physics.

The controller evaluates the slave's kinematics and dynamics from its joint state alone
(positions and velocities), so it is correct however the loop calls it: it never relies on
derived quantities in ``MjData`` being current. Pinocchio's model is parsed from the very MJCF
text that MuJoCo compiles (``pinocchio.buildModelFromMJCF``), including the armature, so the
two cannot disagree about the robot (``tests/test_slave_model.py`` checks them against each
other). Everything is expressed in the slave's base frame.
"""

from __future__ import annotations

import os
import tempfile

import mujoco
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from teleimp_sim.errors import ConfigError
from teleimp_sim.slave import _law
from teleimp_sim.slave.index import SlaveIndex
from teleimp_sim.slave.model import N_JOINTS, SITE_NAMES, build_slave_xml

FloatArray = NDArray[np.float64]
GRAVITY = np.array([0.0, 0.0, -9.81])


def build_pinocchio_model(xml: str | None = None) -> pin.Model:
    """Pinocchio model of the slave parsed from its MJCF text (default: the default slave).

    Args:
        xml: MJCF text of the standalone slave (from :func:`build_slave_xml`).
    """
    text = build_slave_xml() if xml is None else xml
    fd, path = tempfile.mkstemp(suffix=".xml", prefix="kuka_like_")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        model = pin.buildModelFromMJCF(path)
    finally:
        os.unlink(path)
    if model.nq != N_JOINTS or model.nv != N_JOINTS:
        raise ConfigError(
            f"the slave MJCF must have {N_JOINTS} hinge joints, pinocchio found nq={model.nq}",
            field="slave.xml",
        )
    return model


class SlaveDynamics:
    """Kinematics and dynamics of the slave at one joint state, in the base frame.

    After :meth:`update` the attributes hold, for the state passed:

    * ``p`` [m] and ``R`` (3x3): pose of the controlled site;
    * ``J`` (6x7): its geometric Jacobian, linear rows first (base-aligned axes at the site);
    * ``Minv`` (7x7): inverse joint-space inertia (armature included) [1/(kg m^2)];
    * ``nle`` (7,): Coriolis, centrifugal and gravity torques [N m];
    * ``g`` (7,): gravity torques alone [N m].

    Args:
        xml: MJCF text of the standalone slave; default the default slave.
        site: the controlled site, one of ``SITE_NAMES``.
        gravity_base: gravity in the base frame [m/s^2] (rotate the world's gravity into the
            base frame when the base is not upright).
    """

    def __init__(
        self,
        xml: str | None = None,
        *,
        site: str = "tcp",
        gravity_base: ArrayLike = GRAVITY,
    ):
        if site not in SITE_NAMES:
            raise ConfigError(
                f"unknown slave site {site!r}; allowed: {', '.join(SITE_NAMES)}",
                field="controller.site",
            )
        g = np.asarray(gravity_base, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ConfigError(f"must be 3 finite values [m/s^2], got {g!r}", field="gravity")
        self.model = build_pinocchio_model(xml)
        self.model.gravity.linear = g
        self.data = self.model.createData()
        self.site = site
        self.frame_id = self.model.getFrameId(site, pin.FrameType.OP_FRAME)
        self._upper = np.triu(np.ones((N_JOINTS, N_JOINTS), dtype=bool))
        self.p = np.zeros(3)
        self.R = np.eye(3)
        self.J = np.zeros((6, N_JOINTS))
        self.Minv = np.eye(N_JOINTS)
        self.nle = np.zeros(N_JOINTS)
        self.g = np.zeros(N_JOINTS)

    def update(self, q: FloatArray, dq: FloatArray, *, gravity: bool = True) -> None:
        """Evaluate everything at joint positions ``q`` [rad] and velocities ``dq`` [rad/s].

        Every attribute is a fresh array (pinocchio's bindings return copies), safe to keep.
        ``gravity=False`` skips ``g`` (it then keeps its last value).
        """
        self.update_kinematics(q, dq, gravity=gravity)
        self.Minv = self.inverse_inertia(q)

    def update_kinematics(self, q: FloatArray, dq: FloatArray, *, gravity: bool = True) -> None:
        """:meth:`update` without ``Minv`` (the controller needs it only at its redesigns)."""
        model, data = self.model, self.data
        self.nle = pin.nonLinearEffects(model, data, q, dq)
        if gravity:
            self.g = pin.computeGeneralizedGravity(model, data, q)
        pin.computeJointJacobians(model, data, q)
        placement = pin.updateFramePlacement(model, data, self.frame_id)
        self.p = placement.translation  # the returned placement is a fresh copy
        self.R = placement.rotation
        self.J = pin.getFrameJacobian(model, data, self.frame_id, pin.LOCAL_WORLD_ALIGNED)

    def inverse_inertia(self, q: FloatArray) -> FloatArray:
        """Inverse joint-space inertia at ``q`` [rad], armature included [1/(kg m^2)]."""
        # pinocchio fills the upper triangle of Minv only
        Minv = pin.computeMinverse(self.model, self.data, q)
        return np.where(self._upper, Minv, Minv.T)

    def gravity(self, q: FloatArray) -> FloatArray:
        """Gravity torques at ``q`` [rad] [N m] (a fresh array; ``g`` is not updated)."""
        return pin.computeGeneralizedGravity(self.model, self.data, q)


class MujocoSlaveState:
    """The slave's state and kinematics read from MuJoCo's own forward pass, in the base frame.

    The closed loop already has MuJoCo compute the slave's kinematics and bias forces every
    physics tick (``mj_step1``); this reads them instead of recomputing them. After
    :meth:`update` the attributes hold, for the state of ``data`` when its position and
    velocity stages were last computed (``mj_step1``, ``mj_forward``): ``q``, ``dq`` [rad,
    rad/s], ``p`` [m] and ``R`` of the controlled site, its geometric Jacobian ``J`` (6x7,
    linear rows first, base-aligned axes at the site), ``nle`` (Coriolis, centrifugal and
    gravity torques [N m], MuJoCo's ``qfrc_bias``) and, with ``update(gravity=True)``, ``g``
    (the gravity torques alone [N m], ``J_com^T (-m g_world)`` of everything the slave carries,
    from the Jacobian of its subtree's centre of mass): the quantities of
    :class:`SlaveDynamics` (``tests/test_slave_mujoco_state.py`` checks they agree). Like
    ``qfrc_bias``, ``g`` includes any part a task adds to the tool.

    The arrays are read-only views into ``data`` (or into this object's buffers) that stay
    valid for the life of ``data``: read them, do not write them. Nothing in ``data`` is
    modified.

    Args:
        model: the compiled model holding the slave.
        data: its data.
        index: where the slave lives in ``model``.
        site: the controlled site, one of ``SITE_NAMES``.
    """

    def __init__(
        self, model: mujoco.MjModel, data: mujoco.MjData, index: SlaveIndex, site: str = "tcp"
    ):
        if site not in index.site_ids:
            raise ConfigError(
                f"unknown slave site {site!r}; allowed: {', '.join(index.site_ids)}",
                field="controller.site",
            )
        self.model, self.data = model, data
        self._site = index.site_ids[site]
        dof = index.dof_adr
        qpos = index.qpos_adr
        if not (np.all(np.diff(dof) == 1) and np.all(np.diff(qpos) == 1)):
            raise ConfigError(
                "the slave's joints must have consecutive qpos and dof addresses",
                field="slave.prefix",
            )
        sl_q = slice(int(qpos[0]), int(qpos[0]) + N_JOINTS)
        sl_v = slice(int(dof[0]), int(dof[0]) + N_JOINTS)
        self.q = data.qpos[sl_q]
        self.dq = data.qvel[sl_v]
        self.nle = data.qfrc_bias[sl_v]
        self._jac = np.zeros((6, model.nv))
        self._jacp, self._jacr = self._jac[:3], self._jac[3:]
        self._J_world = self._jac[:, sl_v]
        self._p_world = data.site_xpos[self._site]
        self._R_world = data.site_xmat[self._site].reshape(3, 3)
        R_wb = np.asarray(index.R_world_base, dtype=float)
        self._p_wb = np.asarray(index.p_world_base, dtype=float)
        self._aligned = bool(np.array_equal(R_wb, np.eye(3)) and not self._p_wb.any())
        self._R_bw = R_wb.T.copy()
        # gravity torques = J_com^T (-m g) of the subtree of the first moving link
        self._root = int(model.dof_bodyid[int(dof[0])])
        self._gw = -float(model.body_subtreemass[self._root]) * np.asarray(
            model.opt.gravity, dtype=float
        )
        self._jcom = np.zeros((3, model.nv))
        self._Jcom = self._jcom[:, sl_v]
        self.g = np.zeros(N_JOINTS)
        # unit rows selecting the slave's dofs, and M^-1 of those rows (mj_solveM)
        self._unit = np.zeros((N_JOINTS, model.nv))
        self._unit[np.arange(N_JOINTS), np.arange(sl_v.start, sl_v.stop)] = 1.0
        self._minv_rows = np.zeros((N_JOINTS, model.nv))
        self._minv = np.zeros((N_JOINTS, N_JOINTS))
        self._sl_v = sl_v
        self._set_tick_tables(index)
        if self._aligned:
            self.J, self.p, self.R = self._J_world, self._p_world, self._R_world
        else:
            self.J = np.zeros((6, N_JOINTS))
            self.p = np.zeros(3)
            self.R = np.eye(3)

    def update(self, gravity: bool = False) -> None:
        """Compute the site Jacobian of the current forward pass (one ``mj_jacSite``) and,
        with ``gravity``, the gravity torques ``g`` (one ``mj_jacSubtreeCom``)."""
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self._site)
        if gravity:
            mujoco.mj_jacSubtreeCom(self.model, self.data, self._jcom, self._root)
            self.g = self._gw.dot(self._Jcom)
        if not self._aligned:
            R_bw, Jw = self._R_bw, self._J_world
            np.dot(R_bw, Jw[:3], out=self.J[:3])
            np.dot(R_bw, Jw[3:], out=self.J[3:])
            np.dot(R_bw, self._p_world - self._p_wb, out=self.p)
            np.dot(R_bw, self._R_world, out=self.R)

    def _set_tick_tables(self, index: SlaveIndex) -> None:
        """The arguments of the compiled tick (:func:`teleimp_sim.slave._law.mujoco_tick`):
        MjData's arrays and this slave's addresses and frame."""
        m, d = self.model, self.data
        dofs = np.asarray(index.dof_adr, dtype=int)
        joints = m.dof_jntid[dofs]
        if not np.all(m.jnt_type[joints] == mujoco.mjtJoint.mjJNT_HINGE):
            raise ConfigError("the slave's joints must all be hinges", field="slave.prefix")
        ints = np.zeros(_law.N_INTS, dtype=np.int64)
        ints[_law.I_QPOS] = int(index.qpos_adr[0])
        ints[_law.I_DOF] = int(dofs[0])
        ints[_law.I_ALIGNED] = int(self._aligned)
        ints[_law.I_SITE] = self._site
        ints[_law.I_JNT : _law.I_JNT + N_JOINTS] = joints
        bodies = m.jnt_bodyid[joints]
        ints[_law.I_BODY : _law.I_BODY + N_JOINTS] = bodies
        frame = np.zeros(_law.N_FRAME)
        frame[_law.F_R_BW : _law.F_R_BW + 9] = self._R_bw.ravel()
        frame[_law.F_P_WB : _law.F_P_WB + 3] = self._p_wb
        frame[_law.F_GRAVITY : _law.F_GRAVITY + 3] = m.opt.gravity
        frame[_law.F_MASS : _law.F_MASS + N_JOINTS] = m.body_subtreemass[bodies]
        arrays = (
            d.qpos, d.qvel, d.xaxis, d.xanchor, d.site_xpos, d.site_xmat, d.subtree_com,
            d.qfrc_bias, d.ctrl,
        )  # fmt: skip
        no_write = ints.copy()
        no_write[_law.I_CTRL] = -1
        self.tick_tables = (*arrays, no_write, frame)
        ctrl = index.ctrl
        if isinstance(ctrl, slice) and (ctrl.step in (None, 1)) and ctrl.stop - ctrl.start == 7:
            ints[_law.I_CTRL] = ctrl.start
            self.apply_tables = (*arrays, ints, frame)
            self.writes_ctrl = True
        else:  # motors at scattered addresses: the caller writes the torque
            self.apply_tables = self.tick_tables
            self.writes_ctrl = False

    def inverse_inertia(self) -> FloatArray:
        """The slave's inverse joint-space inertia [1/(kg m^2)] of the current forward pass.

        From MuJoCo's factorized mass matrix (one ``mj_solveM``; armature and anything a task
        adds to the tool included). The slave is its own kinematic tree, so its block of
        ``M^-1`` is the inverse of its block of ``M``. Returns this object's buffer,
        overwritten at the next call.
        """
        mujoco.mj_solveM(self.model, self.data, self._minv_rows, self._unit)
        self._minv[:] = self._minv_rows[:, self._sl_v]
        return self._minv
