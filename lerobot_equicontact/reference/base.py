"""The reference-frame provider interface.

A provider turns what a robot can observe of the scene (world-frame point clouds, optionally
colours; in simulation also privileged ground truth) into the reference pose ``g_ref`` (4x4, world
frame) that the localized policy anchors on, plus the candidates it considered and their energies
(lower is better), as Diff-EDF returns them.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np


@dataclass
class SceneObservation:
    """What a provider may look at. Every array is in the world frame.

    ``points`` (N, 3) metres and ``colors`` (N, 3) in [0, 1] from the external depth cameras;
    ``grasp_points`` (M, 3) the gripper/peg cloud in the end-effector frame (Diff-EDF's
    ``O^grasp``); ``true_pose`` the privileged ground-truth reference (simulation only).
    """

    points: np.ndarray | None = None
    colors: np.ndarray | None = None
    grasp_points: np.ndarray | None = None
    true_pose: np.ndarray | None = None
    nominal_pose: np.ndarray | None = None  # prior, e.g. for resolving the 4-fold yaw symmetry


@dataclass
class ReferenceEstimate:
    pose: np.ndarray  # (4, 4) world pose of the reference frame
    candidates: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))  # (K, 4, 4)
    energies: np.ndarray = field(default_factory=lambda: np.zeros((0,)))  # (K,), lower is better


class ReferenceProvider(abc.ABC):
    """Estimate the reference frame from a :class:`SceneObservation`."""

    #: whether the provider needs point clouds (the env then renders its external depth cameras)
    needs_point_cloud: bool = False

    def reset(self, seed: int | None = None) -> None:  # noqa: B027 - optional hook
        """Called at every episode start (re-seed noise, clear caches)."""

    @abc.abstractmethod
    def estimate(self, scene: SceneObservation) -> ReferenceEstimate:
        """Return the estimated reference pose (world frame)."""
