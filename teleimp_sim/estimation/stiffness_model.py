"""The reduced-complexity endpoint-stiffness model of eqs. (5) and (10).

``K_c(p, q) = J^+T(q) [a_cc(p) Kbar_J - G_J(q)] J^+(q)`` (eq. 5) with the co-contraction index
``a_cc(p) = 1 + c1 (1 - exp(-c2 (P_B + P_T))) / (1 + exp(-c2 (P_B + P_T)))`` (eq. 10), which is
``1 + c1 tanh(c2 (P_B + P_T) / 2)``. J is the 6x7 geometric Jacobian at the palm centre in {b}
(linear rows first), so K_c is 6x6: [N/m, N/rad; N, N m/rad] blocks, translational block first.

Beyond the paper (both selectable in the calibration file, both tested):

* ``mapping = "compliance"``: the compliance-consistent map ``K_c = (J K_J^-1 J^T)^-1`` with
  ``K_J = a_cc Kbar_J - G_J`` (projected to SPD first), the stiffness a 7-joint arm with joint
  stiffness K_J really has at its hand, instead of the pseudo-inverse congruence of eq. (5);
* a pose-dependent ``Kbar_J(q) = Kbar_J + sum_k (q_k - q_ref_k) dKbar_dq[k]``, affine in q.

Near singular J (straight elbow) the pseudo-inverse is damped: with sigma_min the smallest
singular value of J, ``J^+ = J^T (J J^T + lambda^2 I)^-1`` and
``lambda^2 = (1 - (sigma_min / dls_sigma)^2) dls_lambda^2`` below ``dls_sigma`` (0 above;
Maciejewski & Klein 1988), and the estimate is flagged singular. Note what damping does to
eq. (5): along the vanishing singular direction the stiffness J^+T K_J J^+ peaks near
sigma_min = dls_lambda and falls to 0 at the singularity itself, where the real arm is rigid;
the compliance mapping tends to a large stiffness there instead. The output is always
symmetric positive definite: its symmetric part, with eigenvalues below ``min_eig`` raised to
``min_eig`` (Higham's projection) and then flagged ``projected``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg.lapack import dposv as _posv
from scipy.linalg.lapack import dpotrf as _potrf

from teleimp_sim.estimation.kinematics import HumanArmKinematics
from teleimp_sim.math import Ellipsoid, asymmetry, ellipsoid, project_spd, volume_index

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Mapping = Literal["stiffness", "compliance"]
MAPPINGS: tuple[str, ...] = ("stiffness", "compliance")
FORMAT_VERSION = 1

_EYE6 = np.eye(6)


class StiffnessResult(NamedTuple):
    """Output of :meth:`StiffnessModel.evaluate` (batched over leading axes).

    Attributes:
        K_c: endpoint stiffness (..., 6, 6), SPD, in {b} at the palm centre.
        a_cc: co-contraction index (...,).
        projected: K_c had to be projected to SPD (...,).
        singular: J was near singular and the damped pseudo-inverse acted (...,).
    """

    K_c: FloatArray
    a_cc: FloatArray
    projected: BoolArray
    singular: BoolArray


@dataclass(frozen=True, eq=False)
class StiffnessModel:
    """Calibrated parameters of the reduced-complexity model and its evaluation.

    Attributes:
        Kbar_J: minimum-activity joint stiffness (7, 7), SPD [N m/rad].
        c1: gain of the co-contraction index (> -1), dimensionless.
        c2: slope of the co-contraction index (> 0), per unit of normalized EMG.
        kinematics: the arm (segment lengths [m], nominal masses); the lengths
            (l_u, l_l, l_h) [m] alone give nominal masses.
        mapping: "stiffness" (eq. 5) or "compliance" ((J K_J^-1 J^T)^-1).
        q_ref: reference posture of the pose-dependent Kbar_J (7,) [rad], or None.
        dKbar_dq: slopes of the pose-dependent Kbar_J (7, 7, 7) [N m/rad^2] (slice k is
            d Kbar_J / d q_k, symmetric), or None.
        dls_sigma: singular value of J below which the pseudo-inverse is damped [m/rad].
        dls_lambda: largest damping of the pseudo-inverse [m/rad].
        min_eig: eigenvalue floor of the SPD projection [SI units of K_c].
        source: where the parameters come from (free text).
        format_version: calibration file format.
    """

    Kbar_J: FloatArray
    c1: float
    c2: float
    kinematics: HumanArmKinematics
    mapping: Mapping = "stiffness"
    q_ref: FloatArray | None = None
    dKbar_dq: FloatArray | None = None
    dls_sigma: float = 0.02
    dls_lambda: float = 0.02
    min_eig: float = 1e-3
    source: str = ""
    format_version: int = FORMAT_VERSION

    def __post_init__(self) -> None:
        from teleimp_sim.estimation.calibration import check_parameters

        for name, value in check_parameters(self).items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "_floor", self.min_eig * _EYE6)
        object.__setattr__(self, "_sig2_eye", self.dls_sigma**2 * _EYE6)

    # --- file I/O -----------------------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path) -> StiffnessModel:
        """Read a calibration TOML file; raises CalibrationError naming file and field."""
        from teleimp_sim.estimation.calibration import load_model

        return load_model(path)

    def save(self, path: str | Path) -> None:
        """Write the calibration as TOML (read back by :meth:`load`)."""
        from teleimp_sim.estimation.calibration import save_model

        save_model(self, path)

    @classmethod
    def default(cls) -> StiffnessModel:
        """The shipped calibration ``calibration/default.toml``."""
        from teleimp_sim.resources import resource_path

        return cls.load(resource_path("calibration", "default.toml"))

    # --- the model ------------------------------------------------------------------------
    def a_cc(self, p_sum: ArrayLike) -> FloatArray:
        """Co-contraction index of eq. (10) for P_B + P_T (normalized EMG, dimensionless)."""
        return 1.0 + self.c1 * np.tanh(0.5 * self.c2 * np.asarray(p_sum, dtype=float))

    def Kbar_J_at(self, q: ArrayLike) -> FloatArray:
        """Kbar_J at posture ``q`` (..., 7) [rad]: constant, or affine in q; (..., 7, 7)."""
        q = np.asarray(q, dtype=float)
        if self.dKbar_dq is None or self.q_ref is None:
            return np.broadcast_to(self.Kbar_J, (*q.shape[:-1], 7, 7))
        return self.Kbar_J + np.einsum("...k,kij->...ij", q - self.q_ref, self.dKbar_dq)

    def joint_stiffness(self, q: ArrayLike, p_b: ArrayLike, p_t: ArrayLike) -> FloatArray:
        """Active joint stiffness a_cc(P_B + P_T) Kbar_J(q) [N m/rad], (..., 7, 7)."""
        a = self.a_cc(np.asarray(p_b, dtype=float) + np.asarray(p_t, dtype=float))
        return a[..., None, None] * self.Kbar_J_at(q)

    def evaluate_terms(
        self, J: FloatArray, G_J: FloatArray, q: ArrayLike, p_sum: ArrayLike
    ) -> StiffnessResult:
        """:meth:`evaluate` from J (..., 6, 7) and G_J (..., 7, 7) of ``q`` (..., 7) [rad].

        Written for speed on batches: the pseudo-inverse comes from (J J^T)^-1, and the
        eigen-decomposition that the damping needs is done only where the cheap
        bound ``sigma_min >= 1 / ||(J J^T)^-1 J||_F`` cannot rule a singular J out; the SPD
        projection only where a Cholesky test fails.
        """
        batch = J.shape[:-2]
        a = np.broadcast_to(self.a_cc(p_sum), batch)
        Kbar = self.Kbar_J if self.dKbar_dq is None else self.Kbar_J_at(q)
        K_J = a[..., None, None] * Kbar - G_J
        Jt = np.swapaxes(J, -1, -2)
        A = J @ Jt
        sig2 = self.dls_sigma**2
        try:
            P = np.linalg.inv(A) @ J  # (J J^T)^-1 J = J^+T (batched inv beats solve here)
            check = np.sum(P * P, axis=(-2, -1)) * sig2 > 1.0  # 1/||P||_F^2 < sigma^2
        except np.linalg.LinAlgError:  # an exactly singular J somewhere in the batch
            P = np.zeros_like(J)
            check = np.ones(batch, dtype=bool)
        singular = np.zeros(batch, dtype=bool)
        lam2 = np.zeros(batch)
        if np.any(check):
            w, V = np.linalg.eigh(A[check])
            sing = w[..., 0] < sig2
            singular[check] = sing
            lam2_c = np.where(sing, 1.0 - np.maximum(w[..., 0], 0.0) / sig2, 0.0)
            lam2_c = lam2_c * self.dls_lambda**2
            lam2[check] = lam2_c
            if self.mapping == "stiffness":
                Vt = np.swapaxes(V, -1, -2)
                P[check] = ((V / (w + lam2_c[..., None])[..., None, :]) @ Vt) @ J[check]
        if self.mapping == "stiffness":
            K = P @ K_J @ np.swapaxes(P, -1, -2)
        else:
            K_J, _ = project_spd(K_J, self.min_eig)
            scale = np.trace(K_J, axis1=-2, axis2=-1) / 7.0
            C = J @ np.linalg.solve(K_J, Jt) + (lam2 / scale)[..., None, None] * _EYE6
            K = np.linalg.inv(C)
        K = 0.5 * (K + np.swapaxes(K, -1, -2))
        try:
            np.linalg.cholesky(K - self.min_eig * _EYE6)
            projected = np.zeros(batch, dtype=bool)
        except np.linalg.LinAlgError:
            K, projected = project_spd(K, self.min_eig)
        return StiffnessResult(K, np.asarray(a), np.asarray(projected), singular)

    def evaluate_one(
        self, J: FloatArray, G_J: FloatArray, q: FloatArray, p_sum: float
    ) -> StiffnessResult:
        """:meth:`evaluate_terms` of one configuration, J (6, 7), G_J (7, 7), with LAPACK's
        Cholesky routines called directly (scipy.linalg.lapack, no wrapper checks). Equal to
        :meth:`evaluate_terms` to rounding; near-singular J and the model variants go through
        :meth:`evaluate_terms` itself. The streaming estimator evaluates eq. (5) compiled
        (:func:`teleimp_sim.estimation._compiled.stiffness`, tested against this) and calls
        this for the model variants."""
        if self.mapping != "stiffness" or self.dKbar_dq is not None:
            return self.evaluate_terms(J, G_J, q, p_sum)
        A = J.dot(J.T)  # ndarray.dot: what @ computes, without the matmul ufunc's overhead
        if _potrf(A - self._sig2_eye)[1] != 0:  # sigma_min(J) < dls_sigma: damp
            return self.evaluate_terms(J, G_J, q, p_sum)
        a = 1.0 + self.c1 * math.tanh(0.5 * self.c2 * p_sum)
        P = _posv(A, J)[1]  # (J J^T)^-1 J = J^+T
        K = P.dot(a * self.Kbar_J - G_J).dot(P.T)
        K = (K + K.T) * 0.5
        projected = _potrf(K - self._floor)[1] != 0
        if projected:
            K, _ = project_spd(K, self.min_eig)
        return StiffnessResult(K, np.float64(a), np.bool_(projected), np.bool_(False))

    def evaluate(
        self,
        q: ArrayLike,
        p_b: ArrayLike,
        p_t: ArrayLike,
        f0: ArrayLike | None = None,
    ) -> StiffnessResult:
        """Endpoint stiffness with its flags, batched over the leading axes of ``q``.

        Args:
            q: joint angles (..., 7) [rad].
            p_b, p_t: normalized biceps and triceps EMG envelopes (dimensionless, >= 0),
                scalars or broadcastable to the batch shape.
            f0: external force (3,) [N] or wrench (6,) [N, N m] on the hand, fixed in {b};
                None: no load (the paper's footnote 1).
        """
        q = np.asarray(q, dtype=float)
        p_sum = np.asarray(p_b, dtype=float) + np.asarray(p_t, dtype=float)
        kin = self.kinematics
        _, J, G = kin.terms(q)
        if f0 is not None:
            G = G + kin.load_torque_derivative(q, f0)
        return self.evaluate_terms(J, G, q, p_sum)

    def K_c(
        self,
        q: ArrayLike,
        p_b: ArrayLike,
        p_t: ArrayLike,
        f0: ArrayLike | None = None,
    ) -> FloatArray:
        """Endpoint stiffness K_c (..., 6, 6) of eq. (5), SPD; see :meth:`evaluate`."""
        return self.evaluate(q, p_b, p_t, f0).K_c

    # --- derived measures -----------------------------------------------------------------
    @staticmethod
    def translational(K_c: ArrayLike) -> FloatArray:
        """The 3x3 translational block [N/m] of K_c (..., 6, 6)."""
        return np.asarray(K_c, dtype=float)[..., :3, :3]

    @staticmethod
    def ellipsoid(K_c: ArrayLike) -> Ellipsoid:
        """Principal stiffnesses (descending) [N/m] and axes of the translational block."""
        return ellipsoid(np.asarray(K_c, dtype=float)[:3, :3])

    @staticmethod
    def volume_index(K_c: ArrayLike) -> FloatArray:
        """lambda1 lambda2 lambda3 [N^3/m^3] of the translational block (batched)."""
        return volume_index(np.asarray(K_c, dtype=float)[..., :3, :3])

    @staticmethod
    def asymmetry(K: ArrayLike) -> FloatArray:
        """||K - K^T|| / ||K + K^T|| (Frobenius), footnote 4 (batched)."""
        return asymmetry(K)
