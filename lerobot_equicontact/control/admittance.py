"""Geometric admittance control (GAC), the paper's appendix "GAC Implementation".

Desired dynamics ``M dV/dt + K_d V + f_G(g, g_d) = F_e`` discretised as

    V_d(k)  = V(k) + Ts * M^-1 (F_e(k) - f_G(k) - K_d V(k))
    g_cmd(k) = g(k) @ exp(hat(V_d(k)) * Ts)

with ``K_d = zeta_factor * blkdiag(sqrt(K_p), sqrt(K_R))`` (the paper: factor 3, overdamped).
``g_cmd`` goes to an inner pose-tracking controller. All quantities are in the body frame of
the measured pose ``g``; the law is left-invariant: moving ``g``, ``g_d`` by one ``g_l`` moves
``g_cmd`` by the same ``g_l`` (the wrench and velocity are body-frame, hence unchanged).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import geometry as geo
from .gains import GAIN_DIM, validate_gains


@dataclass
class GACParams:
    """Parameters of the admittance law.

    ``mass`` is the 6x6 virtual inertia, or 6 diagonal entries, or one scalar. The paper uses
    ``0.5 I`` on its Indy7 (whose own pose tracker adds inertia); in MuJoCo, where the inner
    tracker is ideal-ish, masses below ~5 kg chattered in contact (shared notes), so the
    simulator passes its own values (see ``envs``).
    """

    mass: np.ndarray | float = 0.5
    damping_factor: float = 3.0
    dt: float = 0.005
    max_twist: float | None = None  # optional clip of |V_d| (m/s and rad/s), None = off

    def mass_matrix(self) -> np.ndarray:
        m = np.asarray(self.mass, dtype=np.float64)
        if m.ndim == 0:
            M = np.eye(6) * float(m)
        elif m.shape == (6,):
            M = np.diag(m)
        elif m.shape == (6, 6):
            M = m
        else:
            raise ValueError(f"GACParams.mass: expected a scalar, 6 diagonal values or a 6x6 matrix, got {m.shape}.")
        if not np.all(np.isfinite(M)) or np.any(np.linalg.eigvalsh(0.5 * (M + M.T)) <= 0):
            raise ValueError("GACParams.mass: the virtual inertia must be finite and positive definite.")
        return M


def damping_from_gains(gains: np.ndarray, factor: float = 3.0) -> np.ndarray:
    """``K_d = factor * blkdiag(sqrt(K_p), sqrt(K_R))`` for diagonal gains (6,) -> (6, 6)."""
    return factor * np.diag(np.sqrt(np.asarray(gains, dtype=np.float64)))


@dataclass
class GeometricAdmittanceController:
    """Stateless-in-time GAC step plus the last command, for a 200 Hz outer loop.

    Call :meth:`step` each ``params.dt`` with the measured pose ``g`` (4x4), the measured body
    twist ``V`` (6, ``[v; w]`` in the end-effector frame), the external wrench ``F_e`` on the
    end-effector (6, end-effector frame), the desired pose ``g_d`` and 6 diagonal gains.
    """

    params: GACParams = field(default_factory=GACParams)
    validate: bool = True

    def __post_init__(self) -> None:
        self._M_inv = np.linalg.inv(self.params.mass_matrix())
        self.last_command: np.ndarray | None = None
        self.last_twist: np.ndarray | None = None

    def reset(self) -> None:
        self.last_command = None
        self.last_twist = None

    def commanded_twist(self, g, V, F_e, g_d, gains) -> np.ndarray:
        """The ``V_d`` of the discrete law (6,)."""
        V = np.asarray(V, dtype=np.float64)
        F_e = np.asarray(F_e, dtype=np.float64)
        if self.validate:
            gains = validate_gains(gains)
            for name, vec in (("V (body twist)", V), ("F_e (wrench)", F_e)):
                if vec.shape != (6,) or not np.all(np.isfinite(vec)):
                    raise ValueError(f"{name}: expected 6 finite numbers, got {vec!r}.")
            geo.check_pose(np.asarray(g), "g (measured pose)")
            geo.check_pose(np.asarray(g_d), "g_d (desired pose)")
        gains = np.asarray(gains, dtype=np.float64)
        with geo.checks_disabled():
            f_G = geo.elastic_wrench(g, g_d, gains[:3], gains[3:])
        K_d = damping_from_gains(gains, self.params.damping_factor)
        V_d = V + self.params.dt * self._M_inv @ (F_e - f_G - K_d @ V)
        if self.params.max_twist is not None:
            for sl in (slice(0, 3), slice(3, 6)):
                n = np.linalg.norm(V_d[sl])
                if n > self.params.max_twist:
                    V_d[sl] *= self.params.max_twist / n
        return V_d

    def step(self, g, V, F_e, g_d, gains) -> np.ndarray:
        """One GAC update; returns the pose command ``g_cmd = g exp(hat(V_d) Ts)`` (4x4)."""
        V_d = self.commanded_twist(g, V, F_e, g_d, gains)
        with geo.checks_disabled():
            g_cmd = np.asarray(g, dtype=np.float64) @ geo.se3_exp(V_d * self.params.dt)
        self.last_twist = V_d
        self.last_command = g_cmd
        return g_cmd


__all__ = ["GACParams", "GeometricAdmittanceController", "damping_from_gains", "GAIN_DIM"]
