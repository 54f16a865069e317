"""The flat-dict keys exchanged between our teleoperators, ``lerobot-record`` and the robots.

LeRobot's recorder stores ``robot.action_features`` as the dataset's ``action`` vector (names in
``meta/info.json``) and concatenates every scalar of ``robot.observation_features`` into
``observation.state``. The names below therefore fix the column order of recorded datasets, which
is the project's world-frame schema (``lerobot_equicontact.datasets.schema``, where the names are
defined; ``lerobot-equicontact collect`` writes the same features):

* action (15, :data:`ACTION_KEYS`): the desired end-effector pose in the **world** frame
  ``[p (m), rot6d]`` followed by the 6 **linear** stiffnesses ``(Kp xyz, KR xyz)`` along the
  desired end-effector axes.
* observation (24 scalars, :data:`OBSERVATION_STATE_KEYS`): measured pose (9), wrench in the
  end-effector frame (6) and reference pose ``ref_*`` (9), stored as one ``observation.state`` (24).

Teleoperators may add auxiliary keys (:data:`TELEOP_EXTRA_KEYS`): the recorder ignores keys that
are not action features, and the robot reads them if it understands them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..datasets import schema

#: ``[p, rot6d]`` with rot6d = ``[R[:, 0], R[:, 1]]`` = ``(r11, r21, r31, r12, r22, r32)``
POSE_KEYS: tuple[str, ...] = schema.POSE_NAMES
GAIN_KEYS: tuple[str, ...] = schema.GAIN_NAMES
ACTION_KEYS: tuple[str, ...] = schema.ACTION_NAMES

WRENCH_KEYS: tuple[str, ...] = schema.WRENCH_NAMES
REFERENCE_KEYS: tuple[str, ...] = schema.REFERENCE_POSE_NAMES
OBSERVATION_STATE_KEYS: tuple[str, ...] = schema.STATE_NAMES

#: Gripper command in [0, 1] (0 open, 1 closed); robots without a gripper ignore it.
GRIPPER_KEY = "gripper.cmd"
#: 1.0 on the tick the operator asks for a new scene (simulated robots reset on it).
RESET_KEY = "teleop.reset"
#: Index of the current gain mode in ``GainMode`` order (for display, e.g. rerun).
GAIN_MODE_KEY = "teleop.gain_mode"
TELEOP_EXTRA_KEYS: tuple[str, ...] = (GRIPPER_KEY, RESET_KEY, GAIN_MODE_KEY)


def pack(keys: Sequence[str], values: Sequence[float]) -> dict[str, float]:
    """``{key: float(value)}``; raises if the lengths differ."""
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    if len(values) != len(keys):
        raise ValueError(f"expected {len(keys)} values for keys {keys[0]}..{keys[-1]}, got {len(values)}.")
    return {k: float(v) for k, v in zip(keys, values, strict=True)}


def unpack(data: Mapping[str, float], keys: Sequence[str], what: str) -> np.ndarray:
    """Read ``keys`` from a flat dict as a float64 vector, naming the missing keys if any."""
    missing = [k for k in keys if k not in data]
    if missing:
        raise KeyError(
            f"{what}: missing keys {missing} (expected {list(keys)}); "
            "see lerobot_equicontact.teleop.action_keys for the contract."
        )
    return np.array([float(data[k]) for k in keys], dtype=np.float64)
