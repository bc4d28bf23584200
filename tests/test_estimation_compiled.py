"""The compiled per-frame update (teleimp_sim.estimation._compiled) against the float and numpy
paths it replaces: arm-triangle inversion, chain terms, load term, eq. (5) with damping and SPD
projection, and whole streaming sequences, flags and errors included.

Tolerances: angles, poses and J to 1e-12 (the same closed forms on the same floats); K_c to
1e-9 of its norm (Cholesky and eigh in another order than LAPACK's).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from teleimp_sim.errors import EstimatorInputError, MarkerError
from teleimp_sim.estimation import (
    JOINT_RANGES_DEG,
    HumanArmKinematics,
    MarkerFrame,
    StiffnessEstimate,
    StiffnessEstimator,
    StiffnessModel,
    marker_array_from_joint_angles,
)
from teleimp_sim.estimation import _compiled as _c
from teleimp_sim.estimation import _compiled_model as _cm
from teleimp_sim.estimation.arm_triangle import _CLUSTER, _WINDOW_LO_LIST, solve_one
from teleimp_sim.estimation.components import MATH, solve
from teleimp_sim.math import project_spd
from teleimp_sim.resources import resource_path

KIN = HumanArmKinematics(0.2832, 0.2703, 0.0477)
KBAR = np.diag([40.0, 40.0, 20.0, 30.0, 5.0, 8.0, 8.0])
KBAR[1, 3] = KBAR[3, 1] = -10.0
MODEL = StiffnessModel(KBAR, 3.0, 4.0, KIN)
X1 = math.sin(np.deg2rad(5.0))
LO, HI = np.deg2rad(np.array(JOINT_RANGES_DEG)).T.copy()


def _random_q(rng: np.random.Generator, n: int) -> np.ndarray:
    """Postures over the joint ranges, with near-singular ones (elbow, shoulder, wrist)."""
    q = rng.uniform(LO, HI, (n, 7))
    k = n // 5
    q[:k, 3] = rng.uniform(-0.1, 0.0, k)  # near-straight elbows (damped J, singular band)
    q[k : 2 * k, 1] = rng.uniform(0.0, 0.1, k)  # near gimbal lock
    q[2 * k : 3 * k, 5] = rng.uniform(0.0, 0.1, k)  # wrist near theta_6 = 0
    return q


def _split(m: np.ndarray) -> tuple[np.ndarray, ...]:
    m = np.ascontiguousarray(m, dtype=float)
    return m[0].copy(), m[1].copy(), m[2].copy(), m[3:6].copy()


def _st(model: StiffnessModel = MODEL, **kw) -> np.ndarray:
    return StiffnessEstimator(model, **kw)._st.copy()


def _close_K(K: np.ndarray, ref: np.ndarray, rtol: float = 1e-9) -> None:
    np.testing.assert_allclose(K, ref, rtol=0, atol=rtol * max(1.0, float(np.abs(ref).max())))


# --- arm triangle -------------------------------------------------------------------------
def test_inversion_equals_solve_on_floats() -> None:
    """invert_arm_triangle equals components.solve (MATH): q, the cos/sin it hands the chain,
    and the held / rejected / singular rules, on noisy frames with near-singular postures."""
    rng = np.random.default_rng(11)
    n = 300
    q = _random_q(rng, n)
    markers = marker_array_from_joint_angles(q, KIN) + rng.normal(0.0, 1e-3, (n, 6, 3))
    markers[0, 1] = np.nan  # held
    markers[1, 4] = np.inf  # held
    markers[2, 1] *= 1.2  # elbow 5 cm off: rejected
    markers[3, 3:] = markers[3, 3]  # coincident cluster: ZeroDivisionError -> rejected
    markers[4, 1] = markers[4, 0]  # elbow on the shoulder: ZeroDivisionError -> rejected
    markers[5, 3] = 0.5 * (markers[5, 4] + markers[5, 5])  # distal on the proximal midpoint
    markers[6, 0] = [1e200, -1e200, 0.0]  # overflowing squares: rejected, not NaN
    prev = q + rng.normal(0.0, 0.05, q.shape)
    st = _st()
    counts = {0: 0, _c.SINGULAR: 0, _c.HELD: 0, _c.REJECTED: 0}
    c, s, qk = np.empty(7), np.empty(7), np.empty(7)
    for i in range(n):
        st[_c.S_Q : _c.S_Q + 7] = prev[i]
        status = _c.invert_arm_triangle(*_split(markers[i]), st, c, s, qk)
        q_ref, held, singular, rejected, fk = solve_one(
            markers[i].tolist(), KIN, prev[i].tolist(), 0.02, X1
        )
        expected = _c.HELD * held | _c.SINGULAR * singular | _c.REJECTED * rejected
        assert status == expected, i
        counts[status] += 1
        if fk is None:
            continue
        np.testing.assert_allclose(qk, q_ref, rtol=0, atol=1e-12)
        sol = solve(markers[i].tolist(), prev[i].tolist(), KIN.lengths, _CLUSTER,
                    _WINDOW_LO_LIST, X1, MATH)  # fmt: skip
        assert math.isclose(sol.s6, s[5], rel_tol=0, abs_tol=1e-14)  # the wrist measure
        # cos, sin of the un-windowed angles: those of q
        np.testing.assert_allclose(c, np.cos(q_ref), rtol=0, atol=1e-12)
        np.testing.assert_allclose(s, np.sin(q_ref), rtol=0, atol=1e-12)
    assert counts[_c.SINGULAR] > 40 and counts[0] > 100
    assert counts[_c.HELD] == 2 and counts[_c.REJECTED] == 5


@pytest.mark.parametrize("angle_deg", [0.0, 2.0, 20.0])
def test_inversion_band_width_edge_cases(angle_deg: float) -> None:
    """A zero band width divides by zero on Python floats (every frame rejected): the compiled
    inversion does the same; other widths flag the same frames."""
    rng = np.random.default_rng(12)
    q = _random_q(rng, 60)
    markers = marker_array_from_joint_angles(q, KIN)
    x1 = math.sin(np.deg2rad(angle_deg))
    st = _st(singular_angle=np.deg2rad(angle_deg))
    c, s, qk = np.empty(7), np.empty(7), np.empty(7)
    for i in range(60):
        status = _c.invert_arm_triangle(*_split(markers[i]), st, c, s, qk)
        _, held, singular, rejected, _ = solve_one(markers[i].tolist(), KIN, st[:7], 0.02, x1)
        assert status == _c.HELD * held | _c.SINGULAR * singular | _c.REJECTED * rejected
    assert (status == _c.REJECTED) == (angle_deg == 0.0)


# --- kinematics -----------------------------------------------------------------------------
@pytest.mark.parametrize("which", ["nominal", "mjcf"])
def test_chain_terms_equal_terms_of_floats(which: str) -> None:
    """chain_terms equals HumanArmKinematics.terms_of_floats (T, J, d tau_g/dq), masses on
    three links (nominal) or on all seven (the MJCF arm)."""
    kin = KIN if which == "nominal" else HumanArmKinematics.from_mjcf(
        resource_path("models", "human_arm.xml")
    )  # fmt: skip
    model = StiffnessModel(KBAR, 3.0, 4.0, kin)
    st = _st(model)
    rng = np.random.default_rng(13)
    q = rng.uniform(-np.pi, np.pi, (40, 7))
    origin = rng.uniform(-0.2, 0.2, (40, 3))
    T, J, G = np.empty((4, 4)), np.empty((6, 7)), np.empty((7, 7))
    z, o = np.empty((7, 3)), np.empty((8, 3))
    for i in range(40):
        _c.chain_terms(np.cos(q[i]), np.sin(q[i]), origin[i], st, T, J, G, z, o)
        T_ref, J_ref, G_ref = kin.terms_of_floats(q[i].tolist(), origin[i].tolist())
        np.testing.assert_allclose(T, T_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(J, J_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(G, G_ref, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(G, G.T)
        fr = kin.frames(q[i])
        np.testing.assert_allclose(z, fr.axes, rtol=0, atol=1e-12)
        np.testing.assert_allclose(o, fr.o, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "f0", [[0.0, 0.0, -10.0], [3.0, -2.0, 5.0, 0.0, 0.0, 0.0], [1.0, 2.0, -3.0, 0.4, -0.5, 0.6]]
)
def test_load_derivative_equals_numpy(f0: list[float]) -> None:
    """add_load_derivative adds HumanArmKinematics.load_torque_derivative (not symmetric
    with a moment)."""
    st = _st()
    rng = np.random.default_rng(14)
    f6 = np.zeros(6)
    f6[: len(f0)] = f0
    T, J, G = np.empty((4, 4)), np.empty((6, 7)), np.empty((7, 7))
    z, o = np.empty((7, 3)), np.empty((8, 3))
    for q in rng.uniform(-np.pi, np.pi, (20, 7)):
        _c.chain_terms(np.cos(q), np.sin(q), np.zeros(3), st, T, J, G, z, o)
        G0 = G.copy()
        _c.add_load_derivative(z, o, f6, G)
        ref = KIN.load_torque_derivative(q, np.asarray(f0))
        np.testing.assert_allclose(G - G0, ref, rtol=0, atol=1e-12)


# --- the stiffness model ------------------------------------------------------------------------
def test_cholesky_and_solve() -> None:
    rng = np.random.default_rng(15)
    B = rng.normal(size=(6, 6))
    A = B @ B.T + 0.1 * np.eye(6)
    L = np.empty((6, 6))
    assert _cm.cholesky(A, 0.05, L)
    np.testing.assert_allclose(L, np.linalg.cholesky(A - 0.05 * np.eye(6)), rtol=1e-12)
    w_min = np.linalg.eigvalsh(A)[0]
    assert not _cm.cholesky(A, w_min * (1 + 1e-6), L)  # just past positive definite
    assert not _cm.cholesky(np.full((6, 6), np.nan), 0.0, L)
    assert _cm.cholesky(A, 0.0, L)
    X = np.empty((6, 7))
    rhs = rng.normal(size=(6, 7))
    _cm.cholesky_solve(L, rhs, X)
    np.testing.assert_allclose(X, np.linalg.solve(A, rhs), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("shift", [-1.0, 0.0, 0.5, 3.0])
def test_project_spd_equals_numpy(shift: float) -> None:
    """In-place projection equals teleimp_sim.math.project_spd; untouched when SPD."""
    rng = np.random.default_rng(16)
    B = rng.normal(size=(6, 6))
    K = B @ B.T - shift * np.eye(6)
    ref, changed = project_spd(K, 1e-3)
    out = K.copy()
    _cm.project_spd(out, 1e-3)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    if not changed:
        np.testing.assert_array_equal(out, K)


def _models() -> dict[str, StiffnessModel]:
    return {
        "default": MODEL,
        "tiny Kbar (projected)": StiffnessModel(0.01 * np.eye(7), 3.0, 4.0, KIN),
        "wide damping": StiffnessModel(KBAR, 0.5, 1.0, KIN, dls_sigma=0.2, dls_lambda=0.1),
        "calibrated": StiffnessModel.default(),
    }


@pytest.mark.parametrize("name", list(_models()))
def test_stiffness_equals_evaluate_one(name: str) -> None:
    """stiffness equals StiffnessModel.evaluate_one (and so evaluate_terms): K_c and the
    singular / projected flags, on random and near-singular postures."""
    model = _models()[name]
    rng = np.random.default_rng(17)
    q = _random_q(rng, 150)
    q[:5, 3] = [0.0, -1e-9, -1e-4, -0.02, -0.05]  # at and near the straight elbow
    p = rng.uniform(0.0, 1.0, 150)
    _, Js, Gs = KIN.terms(q)
    K = np.empty((6, 6))
    seen = set()
    for i in range(150):
        J, G = np.ascontiguousarray(Js[i]), np.ascontiguousarray(Gs[i])
        ref = model.evaluate_one(J, G, q[i], p[i])
        a = float(model.a_cc(p[i]))
        args = (model.Kbar_J, model.dls_sigma**2, model.dls_lambda**2, model.min_eig)
        flags = _cm.stiffness(J, G, a, *args, K)
        assert flags == _cm.SINGULAR * bool(ref.singular) | _cm.PROJECTED * bool(ref.projected)
        assert a == pytest.approx(float(ref.a_cc), rel=1e-14)
        _close_K(K, ref.K_c)
        np.testing.assert_array_equal(K, K.T)
        seen.add(flags)
    assert _cm.SINGULAR in seen or _cm.SINGULAR | _cm.PROJECTED in seen
    if name == "tiny Kbar (projected)":
        assert any(f & _cm.PROJECTED for f in seen)


# --- whole streaming updates -------------------------------------------------------------------
class _Reference:
    """StiffnessEstimator.push_markers as it was before the compiled update: solve_one, the
    float chain terms, the numpy load term and StiffnessModel.evaluate_one."""

    def __init__(self, model: StiffnessModel, f0=None, length_tol=0.02, singular_angle=None):
        self.model, self.f0, self.length_tol = model, f0, length_tol
        self.x1 = X1 if singular_angle is None else math.sin(singular_angle)
        self.q = np.deg2rad([90.0, 0.0, 90.0, 0.0, -90.0, 90.0, 0.0]).tolist()
        self.shoulder = [0.0, 0.0, 0.0]

    def push(self, frame: MarkerFrame, p_sum: float):
        kin = self.model.kinematics
        m = frame.as_array().tolist()
        q, held, singular, rejected, fk = solve_one(m, kin, self.q, self.length_tol, self.x1)
        if fk is None:
            T, J, G = kin.terms_of_floats(q, self.shoulder)
        else:
            self.shoulder, self.q = m[0], q
            T, J, G = kin.terms_of_chain(fk, self.shoulder)
        q_arr = np.array(q)
        if self.f0 is not None:
            G = G + kin.load_torque_derivative(q_arr, np.asarray(self.f0, dtype=float))
        res = self.model.evaluate_one(J, G, q_arr, p_sum)
        flags = (held, singular or bool(res.singular), bool(res.projected), rejected)
        return T, q_arr, res.K_c, float(res.a_cc), flags


def _sequence(rng: np.random.Generator, n: int) -> np.ndarray:
    """A smooth path through a straight elbow, with noise, occlusions and bad frames."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    q0 = np.deg2rad([30.0, 60.0, 60.0, -90.0, -90.0, 90.0, 0.0])
    q1 = np.deg2rad([60.0, 3.0, 90.0, 0.0, -90.0, 120.0, 10.0])
    q = q0 + (q1 - q0) * np.sin(np.pi * s) ** 2
    markers = marker_array_from_joint_angles(q, KIN) + rng.normal(0.0, 5e-4, (n, 6, 3))
    markers += [0.01, -0.02, 0.03]  # the shoulder away from the origin of {b}
    markers[7, 2] = np.nan  # held
    markers[8, 1] *= 1.2  # rejected right after a held frame
    markers[15, 3:] = markers[15, 3]  # coincident cluster: rejected
    markers[16:19, 0] = np.nan  # a run of held frames
    return markers


VARIANTS = {
    "default": ({}, MODEL),
    "force": ({"f0": [0.0, 0.0, -10.0]}, MODEL),
    "wrench": ({"f0": [1.0, 2.0, -3.0, 0.4, -0.5, 0.6]}, MODEL),
    "projected": ({}, StiffnessModel(0.01 * np.eye(7), 3.0, 4.0, KIN)),
    "compliance": ({}, StiffnessModel(KBAR, 3.0, 4.0, KIN, mapping="compliance")),
    "pose-dependent": (
        {},
        StiffnessModel(KBAR, 3.0, 4.0, KIN, q_ref=np.zeros(7), dKbar_dq=np.full((7, 7, 7), 0.1)),
    ),
    "non-finite f0 (numpy path)": ({"f0": [0.0, np.nan, 0.0]}, MODEL),
    "tight tolerance": ({"length_tol": 5e-4}, MODEL),
    "wide bands": ({"singular_angle": np.deg2rad(20.0)}, MODEL),
}


@pytest.mark.parametrize("name", list(VARIANTS))
def test_streaming_equals_the_reference_update(name: str) -> None:
    """push_markers equals the float/numpy update frame by frame: q, pose, K_c, a_cc and the
    five flags, on a sequence with noise, held, rejected, singular and damped frames."""
    kw, model = VARIANTS[name]
    rng = np.random.default_rng(18)
    n = 120
    markers = _sequence(rng, n)
    est = StiffnessEstimator(model, emg_timeout=0.02, **kw)
    ref = _Reference(model, **kw)
    p = rng.uniform(0.0, 0.5, (n, 2))
    seen = np.zeros(4, dtype=int)
    for i in range(n):
        t = 0.005 * (i + 1)
        if i % 10 != 9:  # gaps in the EMG make some estimates stale
            est.push_emg(t - 0.001, p[i, 0], p[i, 1], valid=(i % 17 != 0))
        e = est.push_markers(MarkerFrame.from_array(t, markers[i]))
        T, q, K, a_cc, flags = ref.push(MarkerFrame.from_array(t, markers[i]), e.p_b + e.p_t)
        np.testing.assert_allclose(e.q, q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(e.T_b_hand, T, rtol=0, atol=1e-12)
        _close_K(e.K_c, K)
        assert e.a_cc == pytest.approx(a_cc, rel=1e-13)
        assert e.flags[:4] == flags, i
        assert all(type(f) is bool for f in e.flags)
        seen += flags
        assert isinstance(e.a_cc, float) and e.K_c.shape == (6, 6) and e.q.shape == (7,)
    assert seen[0] >= 4 and seen[1] > 0 and seen[3] >= 2
    if name == "projected":
        assert seen[2] > 0


def test_estimates_own_their_arrays() -> None:
    """Each estimate has its own q, T and K_c (the next update writes new ones)."""
    est = StiffnessEstimator(MODEL)
    m = _sequence(np.random.default_rng(19), 20)
    e0 = est.push_markers(MarkerFrame.from_array(0.0, m[0]))
    q0, T0, K0 = e0.q.copy(), e0.T_b_hand.copy(), e0.K_c.copy()
    e1 = est.push_markers(MarkerFrame.from_array(0.005, m[1]))
    np.testing.assert_array_equal(e0.q, q0)
    np.testing.assert_array_equal(e0.T_b_hand, T0)
    np.testing.assert_array_equal(e0.K_c, K0)
    assert not np.shares_memory(e0.K_c, e1.K_c)
    # built by filling its dict: the same object as the constructor's, frozen
    ref = StiffnessEstimate(**{f.name: getattr(e1, f.name) for f in dataclasses.fields(e1)})
    assert vars(ref) == vars(e1)  # the same fields, the same objects
    assert repr(ref) == repr(e1)
    with pytest.raises(dataclasses.FrozenInstanceError):
        e1.t = 0.0  # type: ignore[misc]
    assert e1.ellipsoid is e1.ellipsoid and e1.ellipsoid.eigenvalues.shape == (3,)


@pytest.mark.parametrize(
    "convert",
    [
        lambda x: np.asarray(np.round(x * 1e4), dtype=np.int64),  # integer markers [0.1 mm]
        lambda x: x.astype(np.float32),
        lambda x: np.asfortranarray(np.repeat(x, 2, axis=-1)[..., ::2]),  # strided views
    ],
    ids=["int64", "float32", "strided"],
)
def test_other_array_types_are_converted(convert) -> None:
    """Frames of other dtypes or layouts give what their float64 copies give."""
    rng = np.random.default_rng(20)
    m = _sequence(rng, 20)
    a, b = StiffnessEstimator(MODEL), StiffnessEstimator(MODEL)
    for i in range(4):
        f = MarkerFrame.from_array(0.005 * i, m[i])
        g = MarkerFrame(f.t, *(convert(x) for x in (f.shoulder, f.elbow, f.wrist, f.hand)))
        ref = MarkerFrame(f.t, *(np.array(x, dtype=float) for x in
                                 (g.shoulder, g.elbow, g.wrist, g.hand)))  # fmt: skip
        ea, eb = a.push_markers(g), b.push_markers(ref)
        np.testing.assert_array_equal(ea.K_c, eb.K_c)
        assert ea.flags == eb.flags


def test_changed_options_take_effect() -> None:
    """Assigning model, f0 or length_tol repacks the compiled update's constants."""
    m = _sequence(np.random.default_rng(21), 20)
    frame = MarkerFrame.from_array(0.0, m[0])
    tiny = StiffnessModel(0.01 * np.eye(7), 3.0, 4.0, KIN)
    est = StiffnessEstimator(MODEL)
    est.model, est.f0, est.length_tol = tiny, [0.0, 0.0, -5.0], 1e-6
    e = est.push_markers(frame)
    fresh = StiffnessEstimator(tiny, f0=[0.0, 0.0, -5.0], length_tol=1e-6).push_markers(frame)
    np.testing.assert_array_equal(e.K_c, fresh.K_c)
    assert e.flags.rejected and e.flags == fresh.flags
    with pytest.raises(TypeError, match="must be a StiffnessModel"):
        est.model = "default"


def test_errors_are_unchanged() -> None:
    """Input errors: the same types and messages, the same point in the update (a bad f0
    raises from the load term after the frame was taken, as before)."""
    est = StiffnessEstimator(MODEL, f0=[1.0, 2.0, 3.0, 4.0])
    m = _sequence(np.random.default_rng(22), 20)
    with pytest.raises(ValueError, match="f0 must be a force"):
        est.push_markers(MarkerFrame.from_array(0.0, m[0]))
    with pytest.raises(EstimatorInputError, match="out of order or duplicate"):
        est.push_markers(MarkerFrame.from_array(0.0, m[1]))
    est = StiffnessEstimator(MODEL)
    with pytest.raises(EstimatorInputError, match="marker timestamp must be finite"):
        est.push_markers(MarkerFrame.from_array(np.nan, m[0]))
    for shoulder, hand in [
        (np.zeros(3), np.zeros((3, 2))),  # float64 arrays: checked in the compiled update
        (np.zeros(4), np.zeros((3, 3))),
        (np.zeros((3, 1)), np.zeros((3, 3))),  # other ranks and types: checked in Python
        ([0.0, 0.0, 0.0], np.zeros((3, 3))),
        (np.zeros(3), np.zeros((3, 3), dtype=np.float32)[:, :2]),
    ]:
        bad = MarkerFrame(0.0, shoulder, np.zeros(3), np.zeros(3), hand)
        with pytest.raises(MarkerError, match=r"t = 0\.000000 s is malformed"):
            est.push_markers(bad)
    est.push_markers(MarkerFrame.from_array(0.0, m[0]))  # a malformed frame changes nothing
    with pytest.raises(MarkerError, match="expected a MarkerFrame"):
        est.push_markers(object())


def test_reset_restores_the_initial_posture() -> None:
    m = _sequence(np.random.default_rng(23), 20)
    m[1, 0] = np.nan
    est = StiffnessEstimator(MODEL)
    first = est.push_markers(MarkerFrame.from_array(0.0, m[1]))  # held: q_init at the origin
    est.push_markers(MarkerFrame.from_array(0.005, m[0]))
    est.reset()
    again = est.push_markers(MarkerFrame.from_array(0.0, m[1]))
    np.testing.assert_array_equal(again.q, first.q)
    np.testing.assert_array_equal(again.T_b_hand, first.T_b_hand)
    np.testing.assert_array_equal(again.K_c, first.K_c)
