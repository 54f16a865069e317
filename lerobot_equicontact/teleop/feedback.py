"""In-process pose feedback from a robot to the teleoperator.

``lerobot-record`` never hands the robot's observation to a plugin teleoperator (it calls
``teleop.send_feedback`` only for one built-in robot), yet an end-effector-pose teleoperator must
start integrating from the robot's measured pose and re-anchor when a simulated scene resets.
Robot and teleoperator run in the same process, so the robot publishes its latest measured pose on
a named channel and the teleoperator reads it on each ``get_action``:

* :class:`~lerobot_equicontact.robots.equicontact_sim.EquiContactSim` publishes on
  :data:`DEFAULT_CHANNEL` (``"equicontact_ee_pose"``);
* any other robot (or a custom loop) can do the same with :func:`publish`, or call the
  teleoperator's ``send_feedback({"x": ..., ..., "r32": ...})`` (LeRobot's API).

``episode`` is an integer that changes whenever the robot's scene is reset: the teleoperator
re-anchors its desired pose to the measured one when it sees a new value.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PoseFeedback:
    pose: np.ndarray  # (4, 4) measured end-effector pose in the world
    episode: int
    stamp: float
    # Optional box (low (3), high (3)) the robot accepts desired positions in; teleops clamp to it.
    workspace: tuple[np.ndarray, np.ndarray] | None = None


#: The channel our robots publish on and our teleoperators read by default.
DEFAULT_CHANNEL = "equicontact_ee_pose"

_lock = threading.Lock()
_channels: dict[str, PoseFeedback] = {}


def publish(channel: str, pose: np.ndarray, episode: int = 0, workspace=None) -> None:
    pose = np.array(pose, dtype=np.float64)
    if pose.shape != (4, 4):
        raise ValueError(f"pose: expected a (4, 4) homogeneous matrix, got shape {pose.shape}.")
    if workspace is not None:
        workspace = (np.asarray(workspace[0], dtype=np.float64), np.asarray(workspace[1], dtype=np.float64))
    with _lock:
        _channels[channel] = PoseFeedback(pose, int(episode), time.monotonic(), workspace)


def latest(channel: str) -> PoseFeedback | None:
    with _lock:
        return _channels.get(channel)


def clear(channel: str | None = None) -> None:
    with _lock:
        if channel is None:
            _channels.clear()
        else:
            _channels.pop(channel, None)
