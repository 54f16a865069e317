"""Execution noise for demonstration collection (DART, Laskey et al. 2017).

A scripted expert that executes its own commands perfectly only ever visits the states of its own
trajectories: the data holds almost no examples of *correcting* an error, e.g. a yaw error while
the peg already touches the board. A policy whose action is relative to its current pose
(EquiContact's ``g^-1 g_d``) then drifts into states the data never showed, and nothing tells it how
to come back. DART fixes this at collection time: the env executes a perturbed command
``g_d exp(delta)`` while the dataset records the expert's clean command ``g_d`` as the label, so the
demonstrations contain the expert's corrections of the perturbations.

``delta`` is a per-episode Ornstein-Uhlenbeck process in the desired end-effector frame (a body
twist ``[v; w]``, stationary standard deviation ``position_std`` (m) per axis and
``rotation_std_deg`` per axis, correlation ``exp(-dt / correlation_time_s)`` per 30 Hz step). The
perturbation is right-multiplied, so it is the same for every platform pose: the collected data
stays left-equivariant.
"""

from __future__ import annotations

import numpy as np

from .. import geometry as geo
from ..datasets import schema


class ExecutionNoise:
    """``noise.reset(seed); executed = noise.perturb(action)`` with ``action`` the env's world action."""

    def __init__(
        self,
        position_std: float = 0.0,
        rotation_std_deg: float = 0.0,
        correlation_time_s: float = 0.6,
        dt: float = 1.0 / schema.FPS,
    ):
        for name, value in (("position_std", position_std), ("rotation_std_deg", rotation_std_deg)):
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"ExecutionNoise.{name}: expected a finite value >= 0, got {value}.")
        if not correlation_time_s > 0:
            raise ValueError(f"ExecutionNoise.correlation_time_s: expected > 0, got {correlation_time_s}.")
        self.std = np.r_[[float(position_std)] * 3, [np.deg2rad(float(rotation_std_deg))] * 3]
        self.rho = float(np.exp(-dt / correlation_time_s))
        self.reset()

    @property
    def enabled(self) -> bool:
        return bool(np.any(self.std > 0))

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode: a fresh RNG stream and a draw from the stationary distribution."""
        self.rng = np.random.default_rng(seed)
        self.delta = self.rng.normal(size=6) * self.std

    def perturb(self, action: np.ndarray) -> np.ndarray:
        """Advance the process one step and return ``action`` with its pose ``g_d`` replaced by
        ``g_d exp(delta)`` (gains and any trailing entries unchanged). No-op when disabled."""
        if not self.enabled:
            return action
        self.delta = self.rho * self.delta + np.sqrt(1.0 - self.rho**2) * self.std * self.rng.normal(size=6)
        out = np.asarray(action, dtype=np.float64).copy()
        n = schema.WORLD_POSE_DIM
        with geo.checks_disabled():
            g_d = geo.pos_rot6d_to_pose(out[:n])
            out[:n] = geo.pose_to_pos_rot6d(g_d @ geo.se3_exp(self.delta))
        return out.astype(np.asarray(action).dtype)
