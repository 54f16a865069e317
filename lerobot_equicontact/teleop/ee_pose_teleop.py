"""Shared core of our teleoperators: a 6-DoF twist integrated into a desired pose, plus gains.

Contract (works with ``lerobot-record`` and with any robot that accepts end-effector pose targets):

* **Output** of ``get_action()``: the project's world-frame action, keys
  :data:`~lerobot_equicontact.teleop.action_keys.ACTION_KEYS` = desired pose ``g_d`` as
  ``[p, rot6d]`` and the 6 linear gains of the current gain mode, plus the auxiliary keys
  ``gripper.cmd``, ``teleop.reset`` and ``teleop.gain_mode``.
* **Integration**: the *desired* pose is integrated, not the measured one (under admittance
  control the measured pose lags behind in contact, and integrating the measured pose would make
  pushing impossible). With twist ``xi = [v; w]`` from the device and period ``dt``::

      frame="world":  p_d += v dt,         R_d = exp(w dt) R_d
      frame="ee":     p_d += R_d v dt,     R_d = R_d exp(w dt)

  (:func:`lerobot_equicontact.geometry.displace_pose`; rotation is about the tool point).
* **Anchoring**: ``g_d`` starts at the robot's *measured* pose and re-starts there when the
  robot reports a new episode (scene reset). The measured pose comes from the in-process
  feedback channel (:mod:`.feedback`, published by our simulated robot), from
  ``send_feedback({"x": ..., ..., "r32": ..., "episode": n})`` (LeRobot's teleop feedback API), or from
  ``initial_pose`` in the config. With a measured pose, ``|p_d - p| <= max_lead_m`` is enforced
  so a blocked robot does not accumulate an unbounded spring force, and the desired position is
  clamped to the workspace box the robot publishes (if any), so what is recorded is what is sent.
* **Gain modes**: keys ``s``/``a``/``f``/``d`` (low/high/contact/insertion, the authors' keys) or
  device buttons; each change is logged with the new gains. ``g`` toggles the gripper, ``z``
  asks the robot for a new scene. The keys ``n``, ``r``, ``q`` and arrows belong to
  ``lerobot-record`` (next / re-record / quit) and are never used here.
"""

from __future__ import annotations

import logging
import os
import sys
import threading
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from lerobot.teleoperators.config import TeleoperatorConfig
from lerobot.teleoperators.teleoperator import Teleoperator
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

from .. import geometry as geo
from ..datasets.schema import FPS
from . import feedback as feedback_channel
from .action_keys import (
    ACTION_KEYS,
    GAIN_KEYS,
    GAIN_MODE_KEY,
    GRIPPER_KEY,
    POSE_KEYS,
    RESET_KEY,
    TELEOP_EXTRA_KEYS,
    pack,
    unpack,
)
from .gain_mode_selector import GainModeSelector, mode_keys_from
from .twist import TwistMapping

logger = logging.getLogger(__name__)

#: Keys owned by lerobot-record's own listener (next episode, re-record, quit).
RECORDER_KEYS = frozenset({"n", "r", "q"})
GRIPPER_TOGGLE_KEY = "g"
RESET_SCENE_KEY = "z"


def pynput_keyboard():
    """``pynput.keyboard`` if it can capture global key events here, else None.

    Linux needs an X11 display (``DISPLAY``, not Wayland). Checked on each call (LeRobot's own
    ``pynput_can_capture`` caches its answer for the whole process).
    """
    if sys.platform.startswith("linux"):
        wayland = os.environ.get("XDG_SESSION_TYPE", "").lower() == "wayland" or os.environ.get("WAYLAND_DISPLAY")
        if not os.environ.get("DISPLAY") or wayland:
            return None
    try:
        from pynput import keyboard
    except Exception as e:  # no reachable X server, missing backend
        logger.info("pynput keyboard backend unavailable: %s", e)
        return None
    return keyboard


@dataclass(kw_only=True)
class EEPoseTeleopConfig(TeleoperatorConfig):
    """Options common to our teleoperators (not registered itself)."""

    # --- motion ---
    # Frame of the commanded twist: "world" (axes of the world/base frame) or "ee" (tool axes).
    frame: str = "world"
    # Speed at full deflection: m/s and rad/s.
    linear_speed: float = 0.05
    angular_speed: float = 0.5
    # Fraction of full deflection ignored around rest (per axis), rescaled continuously.
    deadzone: float = 0.1
    # Twist axis i is driven by device axis axis_map[i] times axis_signs[i].
    axis_map: list[int] = field(default_factory=lambda: [0, 1, 2, 3, 4, 5])
    axis_signs: list[float] = field(default_factory=lambda: [1.0] * 6)
    # Integration period (s): one get_action per recorder frame.
    dt: float = 1.0 / FPS
    # --- anchoring to the measured pose ---
    # In-process channel the robot publishes its measured pose on (None: only send_feedback/initial_pose).
    feedback_channel: str | None = feedback_channel.DEFAULT_CHANNEL
    # Fallback start pose [p (3), rot6d (6)] in the world when no measured pose is available.
    initial_pose: list[float] | None = None
    # Maximum distance (m) the desired position may lead the measured one (None: unbounded).
    max_lead_m: float | None = 0.05
    # --- gain modes ---
    initial_mode: str = "high"
    # Keys for (low, high, contact, insertion); the paper's authors used s, a, f, d.
    mode_keys: list[str] = field(default_factory=lambda: ["s", "a", "f", "d"])
    # Listen to the keyboard (pynput, needs an X display) for mode/gripper/reset keys.
    listen_keys: bool = True

    def __post_init__(self):
        if self.frame not in ("world", "ee"):
            raise ValueError(f"frame: expected 'world' or 'ee', got {self.frame!r}.")
        if not self.dt > 0:
            raise ValueError(f"dt: must be > 0 (s), got {self.dt}.")
        if self.initial_pose is not None and len(self.initial_pose) != len(POSE_KEYS):
            raise ValueError(
                f"initial_pose: expected 9 numbers [x, y, z, rot6d(6)], got {len(self.initial_pose)}."
            )
        if self.max_lead_m is not None and not self.max_lead_m > 0:
            raise ValueError(f"max_lead_m: must be > 0 or None, got {self.max_lead_m}.")
        mode_keys_from(self.mode_keys)  # validates
        TwistMapping(tuple(self.axis_map), tuple(self.axis_signs), self.deadzone, self.linear_speed,
                     self.angular_speed)  # validates


class EEPoseTeleop(Teleoperator):
    """Base class; subclasses implement ``_open_input``, ``_read_axes`` and ``_close_input``."""

    config_class = EEPoseTeleopConfig
    name = "equicontact_ee_pose"

    def __init__(self, config: EEPoseTeleopConfig):
        super().__init__(config)
        self.config = config
        self.mapping = TwistMapping(tuple(config.axis_map), tuple(config.axis_signs), config.deadzone,
                                    config.linear_speed, config.angular_speed)
        self.modes = GainModeSelector(config.initial_mode, mode_keys_from(config.mode_keys))
        self._events: deque[tuple[str, object]] = deque()
        self._held: set[str] = set()
        self._lock = threading.Lock()
        self._listener = None
        self._connected = False
        self._g_d: np.ndarray | None = None
        self._measured: np.ndarray | None = None
        self._episode: int | None = None
        self._gripper = 0.0
        self._reset_requested = False
        self._workspace: tuple[np.ndarray, np.ndarray] | None = None
        self.last_twist = np.zeros(6)

    # ------------------------------------------------------------------ LeRobot API
    @property
    def action_features(self) -> dict:
        return dict.fromkeys(ACTION_KEYS + TELEOP_EXTRA_KEYS, float)

    @property
    def feedback_features(self) -> dict:
        return dict.fromkeys(POSE_KEYS, float)

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    def connect(self, calibrate: bool = True) -> None:
        if self._connected:
            raise DeviceAlreadyConnectedError(f"{self} is already connected.")
        self._open_input()
        if self.config.listen_keys:
            self._start_key_listener()
        self._connected = True
        logger.info("[equicontact teleop] %s connected; %s", self.name, self.modes.status_line())

    def disconnect(self) -> None:
        if not self._connected:
            raise DeviceNotConnectedError(f"{self} is not connected.")
        if self._listener is not None:
            self._listener.stop()
            self._listener.join(timeout=0.5)  # XRecord may only return on the next X event
            self._listener = None
        self._close_input()
        self._connected = False

    def send_feedback(self, feedback: dict) -> None:
        """Measured pose :data:`POSE_KEYS` (9, world ``[p, rot6d]``) and optionally ``episode`` (int)."""
        pose = geo.pos_rot6d_to_pose(unpack(feedback, POSE_KEYS, "send_feedback"))
        self._on_measured(pose, feedback.get("episode"))

    def get_action(self) -> dict[str, float]:
        if not self._connected:
            raise DeviceNotConnectedError(f"{self} is not connected; call connect() first.")
        axes = self._read_axes()
        self._drain_events()
        if self.config.feedback_channel is not None:
            sample = feedback_channel.latest(self.config.feedback_channel)
            if sample is not None:
                self._on_measured(sample.pose, sample.episode)
                self._workspace = sample.workspace
        if self._g_d is None:
            self._anchor_without_feedback()
        twist = self.mapping(axes)
        self.last_twist = twist
        frame = "world" if self.config.frame == "world" else "body"
        g_d = geo.displace_pose(self._g_d, twist * self.config.dt, frame)
        self._g_d = self._limit_workspace(self._limit_lead(g_d))
        action = pack(POSE_KEYS, geo.pose_to_pos_rot6d(self._g_d))
        action.update(pack(GAIN_KEYS, self.modes.gains))
        action[GRIPPER_KEY] = self._gripper
        action[RESET_KEY] = 1.0 if self._reset_requested else 0.0
        action[GAIN_MODE_KEY] = float(self.modes.index)
        self._reset_requested = False
        return action

    # ------------------------------------------------------------------ operator input
    def press_key(self, key: str) -> None:
        """Queue a key press (thread-safe; the pynput callback and tests call this)."""
        with self._lock:
            self._held.add(key)
            self._events.append(("key", key))

    def release_key(self, key: str) -> None:
        with self._lock:
            self._held.discard(key)

    def held_keys(self) -> set[str]:
        with self._lock:
            return set(self._held)

    def _queue_button(self, index: int, pressed: bool) -> None:
        with self._lock:
            self._events.append(("button", (index, pressed)))

    def _drain_events(self) -> None:
        while True:
            with self._lock:
                if not self._events:
                    return
                kind, payload = self._events.popleft()
            if kind == "key":
                self._handle_key(payload)
            else:
                self._handle_button(*payload)

    def _handle_key(self, key: str) -> None:
        if key in self.modes.keys:
            self.modes.press(key)
        elif key == GRIPPER_TOGGLE_KEY:
            self.toggle_gripper()
        elif key == RESET_SCENE_KEY:
            self.request_reset()
        elif key in RECORDER_KEYS or key in self._motion_keys():
            pass
        elif len(key) == 1 and key.isprintable():
            self.modes.press(key)  # warns: not a gain-mode key

    def _handle_button(self, index: int, pressed: bool) -> None:  # overridden by devices with buttons
        pass

    def _motion_keys(self) -> frozenset[str]:
        return frozenset()

    def toggle_gripper(self) -> None:
        self._gripper = 0.0 if self._gripper > 0.5 else 1.0
        logger.info("[equicontact teleop] gripper %s", "closed" if self._gripper > 0.5 else "open")

    def request_reset(self) -> None:
        self._reset_requested = True
        logger.info("[equicontact teleop] new scene requested")

    def _start_key_listener(self) -> None:
        keyboard = pynput_keyboard()
        if keyboard is None:
            self._no_key_listener()
            return

        def char_of(key) -> str | None:
            return getattr(key, "char", None)

        def on_press(key):
            c = char_of(key)
            if c:
                self.press_key(c)

        def on_release(key):
            c = char_of(key)
            if c:
                self.release_key(c)

        self._listener = keyboard.Listener(on_press=on_press, on_release=on_release)
        self._listener.start()
        self._listener.wait()

    def _no_key_listener(self) -> None:
        logger.warning(
            "[equicontact teleop] no X11 display for pynput: gain-mode keys (%s) are unavailable; "
            "use the device buttons, or run under an X session (or xvfb-run).",
            "/".join(self.modes.keys),
        )

    # ------------------------------------------------------------------ anchoring
    def _on_measured(self, pose: np.ndarray, episode) -> None:
        self._measured = np.asarray(pose, dtype=np.float64)
        new_episode = episode is not None and episode != self._episode
        if self._g_d is None or new_episode:
            self._g_d = self._measured.copy()
            if new_episode and self._episode is not None:
                self.modes.reset()
                logger.info("[equicontact teleop] new episode %s: re-anchored; %s", episode,
                            self.modes.status_line())
            self._episode = episode

    def _anchor_without_feedback(self) -> None:
        if self.config.initial_pose is None:
            raise RuntimeError(
                f"{self.name}: no pose to integrate from. The teleoperator emits absolute end-effector "
                "targets and needs the robot's measured pose: the robot must publish it on feedback channel "
                f"{self.config.feedback_channel!r} (equicontact_sim does), or call "
                "teleop.send_feedback({'x': ..., 'y': ..., ..., 'r32': ...}), or set "
                "--teleop.initial_pose='[x, y, z, r11, r21, r31, r12, r22, r32]'."
            )
        self._g_d = geo.pos_rot6d_to_pose(np.asarray(self.config.initial_pose, dtype=np.float64))

    def _limit_lead(self, g_d: np.ndarray) -> np.ndarray:
        if self._measured is None or self.config.max_lead_m is None:
            return g_d
        lead = g_d[:3, 3] - self._measured[:3, 3]
        dist = float(np.linalg.norm(lead))
        if dist > self.config.max_lead_m:
            g_d = g_d.copy()
            g_d[:3, 3] = self._measured[:3, 3] + lead * (self.config.max_lead_m / dist)
        return g_d

    def _limit_workspace(self, g_d: np.ndarray) -> np.ndarray:
        if self._workspace is None:
            return g_d
        g_d = g_d.copy()
        g_d[:3, 3] = np.clip(g_d[:3, 3], self._workspace[0], self._workspace[1])
        return g_d

    # ------------------------------------------------------------------ device hooks
    def _open_input(self) -> None:
        raise NotImplementedError

    def _read_axes(self) -> np.ndarray:
        raise NotImplementedError

    def _close_input(self) -> None:
        pass
