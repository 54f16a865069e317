"""Feature names and layouts of the project's datasets: the one place every component reads.

World-frame datasets are LeRobot's native recorder layout: ``lerobot-record`` on the simulated
robot (``--robot.type=equicontact_sim``) and ``lerobot-equicontact collect`` write the same
feature dict (:func:`lerobot_equicontact.datasets.record.world_features`, built with LeRobot's
``hw_to_dataset_features`` from the robot's feature spec), one row per 30 Hz step:

==================================  =====  ==================================================
key                                 shape  meaning
==================================  =====  ==================================================
``observation.state``               24     :data:`STATE_NAMES`: measured end-effector pose in
                                           the world ``[p, rot6d]`` (9, ``x..r32``), F/T
                                           ``[f; m]`` in the end-effector frame,
                                           gravity-compensated (6, ``fx..mz``), reference
                                           (hole) frame in the world ``[p, rot6d]`` (9,
                                           ``ref_x..ref_r32``)
``observation.images.wrist_left``   HxWx3  left wrist camera (video)
``observation.images.wrist_right``  HxWx3  right wrist camera (video)
``action``                          15     :data:`ACTION_NAMES`: commanded desired pose
                                           ``[p, rot6d]`` + 6 linear gains; further named
                                           columns (e.g. ``gripper.cmd``) may follow
==================================  =====  ==================================================

Readers locate the parts by the names stored in ``meta/info.json``
(:func:`state_part_indices`, :func:`action_part_indices`), never by position alone.

Before this layout, world datasets had three vector features (``observation.state`` 9,
``observation.wrench`` 6, ``observation.reference_pose`` 9: the *split* layout, :data:`WRENCH`,
:data:`REFERENCE_POSE`); ``convert`` still reads it. The same two keys are the simulator env's
observation keys under ``lerobot-eval`` (``envs/configs.py``), which are not datasets.

End-effector-frame datasets (written by ``lerobot-equicontact convert``):

==================================  =====  ==================================================
``observation.state``               12     ``[GCEV(g, g_ref) (6), wrench (6)]`` (pick too; GCEV alone, 6, without F/T)
``observation.ee_pose_in_ref``      9      ``g_ref^-1 g`` as ``[p, rot6d]``: lets training re-draw
                                           reference noise per sample (left-invariant, no world pose)
images                              as above
``action``                          12     ``g^-1 g_d`` as ``[p, rotvec]`` + ``log10`` gains
                                           (+ the world action's extra columns, unchanged)
==================================  =====  ==================================================

rot6d = first two columns of R; rotvec = axis * angle; gains ``(Kp xyz, KR xyz)`` along the
desired end-effector frame's axes. Names: :data:`GCEV_NAMES`, :data:`EE_STATE_NAMES`,
:data:`EE_ACTION_NAMES`.

Also defined here, once: the rate :data:`FPS` (the env's ``CONTROL_FPS``), the camera names
:data:`WRIST_CAMERAS` / :data:`EXTERNAL_CAMERAS`. This module imports only :mod:`..errors` and
:mod:`..geometry` (``WORLD_POSE_DIM`` is geometry's ``POS_ROT6D_DIM``); every other layer reads it
(``tests/test_import_graph.py``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import UserError
from ..geometry.layouts import POS_ROT6D_DIM

STATE = "observation.state"
#: split (pre-unification) world layout and env observation keys; see the module docstring
WRENCH = "observation.wrench"
REFERENCE_POSE = "observation.reference_pose"
EE_POSE_IN_REF = "observation.ee_pose_in_ref"
#: a task's privileged training label (``Task.label_dims``, ``collect --task-labels``), in the task's
#: reference frame, carried unchanged by ``convert``; e.g. wiping's ``observation.marker_line`` (6)
LABEL_PREFIX = "observation."
ACTION = "action"
IMAGE_PREFIX = "observation.images."
#: the simulator's cameras (``envs.scene`` places them; ``--env.cameras`` chooses among them)
WRIST_CAMERAS = ("wrist_left", "wrist_right")
EXTERNAL_CAMERAS = ("external_left", "external_right")

WORLD_POSE_DIM = POS_ROT6D_DIM  # 9: [p, rot6d] (geometry.layouts defines the layout)
WRENCH_DIM = 6
GAIN_DIM = 6
WORLD_ACTION_DIM = WORLD_POSE_DIM + GAIN_DIM  # 15
REL_POSE_DIM = 6  # [p, rotvec]
EE_STATE_DIM = 12  # [gcev, wrench]
EE_ACTION_DIM = REL_POSE_DIM + GAIN_DIM  # 12

#: the control / recording rate (Hz): env steps, robot loop, datasets
FPS = 30

# ---------------------------------------------------------------- names of the world layout
#: ``[p, rot6d]`` with rot6d = ``[R[:, 0], R[:, 1]]`` = ``(r11, r21, r31, r12, r22, r32)``
POSE_NAMES: tuple[str, ...] = ("x", "y", "z", "r11", "r21", "r31", "r12", "r22", "r32")
WRENCH_NAMES: tuple[str, ...] = ("fx", "fy", "fz", "mx", "my", "mz")
REFERENCE_POSE_NAMES: tuple[str, ...] = tuple(f"ref_{k}" for k in POSE_NAMES)
GAIN_NAMES: tuple[str, ...] = ("kp_x", "kp_y", "kp_z", "kr_x", "kr_y", "kr_z")

#: the parts of the world ``observation.state`` (24), in stored order
STATE_PARTS: dict[str, tuple[str, ...]] = {
    "pose": POSE_NAMES,
    "wrench": WRENCH_NAMES,
    "reference_pose": REFERENCE_POSE_NAMES,
}
STATE_NAMES: tuple[str, ...] = POSE_NAMES + WRENCH_NAMES + REFERENCE_POSE_NAMES
WORLD_STATE_DIM = len(STATE_NAMES)  # 24
#: slices of the parts in a vector stored with exactly :data:`STATE_NAMES`
STATE_SLICES: dict[str, slice] = {
    "pose": slice(0, 9),
    "wrench": slice(9, 15),
    "reference_pose": slice(15, 24),
}
#: the parts of the world ``action`` (15 + optional extra columns)
ACTION_PARTS: dict[str, tuple[str, ...]] = {"pose": POSE_NAMES, "gains": GAIN_NAMES}
ACTION_NAMES: tuple[str, ...] = POSE_NAMES + GAIN_NAMES

# ---------------------------------------------------------------- names of the end-effector layout
#: ``GCEV(g, g_ref)`` = ``[e_p, e_R]`` (6), the first part of the EE ``observation.state``
GCEV_NAMES: tuple[str, ...] = ("e_px", "e_py", "e_pz", "e_rx", "e_ry", "e_rz")
#: the EE ``observation.state`` with F/T (12): GCEV then the wrench (:data:`WRENCH_NAMES`)
EE_STATE_NAMES: tuple[str, ...] = GCEV_NAMES + WRENCH_NAMES
#: the EE ``action`` (12): ``g^-1 g_d`` as ``[p, rotvec]`` + ``log10`` gains
EE_ACTION_NAMES: tuple[str, ...] = ("x", "y", "z", "rx", "ry", "rz",
                                    "log_kp_x", "log_kp_y", "log_kp_z", "log_kr_x", "log_kr_y", "log_kr_z")

#: how to obtain a dataset with this layout (for error messages)
HOW_TO_RECORD = (
    "record it with `lerobot-record --robot.type=equicontact_sim ...` or `lerobot-equicontact collect` "
    "(names: lerobot_equicontact/datasets/schema.py)"
)


class SchemaError(UserError):
    """A dataset's features do not have this project's layout; the message names what is missing."""


def image_key(camera: str) -> str:
    return IMAGE_PREFIX + camera


def label_key(name: str) -> str:
    return LABEL_PREFIX + name


def _missing_message(key: str, missing: Sequence[str], names: Sequence[str] | None) -> str:
    have = "no names" if not names else f"{len(names)} names {list(names)[:6]}{'...' if len(names) > 6 else ''}"
    return f"{key}: lacks the name(s) {list(missing)} (it has {have}); {HOW_TO_RECORD}."


def state_part_indices(names: Sequence[str] | None, key: str = STATE) -> dict[str, np.ndarray]:
    """Positions of the pose / wrench / reference-pose names in a world ``observation.state``.

    Raises :class:`SchemaError` naming the missing names (and how to record a dataset that has them).
    """
    names = list(names or [])
    pos = {n: i for i, n in enumerate(names)}
    missing = [n for n in STATE_NAMES if n not in pos]
    if missing:
        raise SchemaError(_missing_message(key, missing, names))
    return {part: np.array([pos[n] for n in part_names]) for part, part_names in STATE_PARTS.items()}


def action_part_indices(names: Sequence[str] | None, dim: int, key: str = ACTION) -> tuple[np.ndarray, list[str]]:
    """``(indices of ACTION_NAMES, extra column names)`` of a world ``action`` of width ``dim``.

    The 15 columns are found by name; the other columns (e.g. ``gripper.cmd``) are the extras, in
    stored order. An unnamed action must be exactly 15 wide (``[p, rot6d, gains]``).
    """
    if not names:
        if dim != WORLD_ACTION_DIM:
            raise SchemaError(f"{key}: {dim} unnamed columns; expected {WORLD_ACTION_DIM} ([p, rot6d] + 6 gains) "
                              f"or named columns including {list(ACTION_NAMES)}; {HOW_TO_RECORD}.")
        return np.arange(WORLD_ACTION_DIM), []
    names = list(names)
    if len(names) != dim:
        raise SchemaError(f"{key}: {len(names)} names for {dim} columns in meta/info.json.")
    pos = {n: i for i, n in enumerate(names)}
    missing = [n for n in ACTION_NAMES if n not in pos]
    if missing:
        raise SchemaError(_missing_message(key, missing, names))
    idx = np.array([pos[n] for n in ACTION_NAMES])
    return idx, [n for n in names if n not in set(ACTION_NAMES)]


def robot_observation_features(cameras: Sequence[str] = WRIST_CAMERAS, image_size: int | tuple[int, int] = 128) -> dict:
    """``Robot.observation_features`` of a world-frame robot: the 24 state names (float) and one
    ``(H, W, 3)`` image per camera. ``lerobot-record`` turns it into the dataset features."""
    h, w = (image_size, image_size) if isinstance(image_size, int) else image_size
    feats: dict = dict.fromkeys(STATE_NAMES, float)
    for cam in cameras:
        feats[cam] = (h, w, 3)
    return feats


def robot_action_features(extra: Sequence[str] = ()) -> dict:
    """``Robot.action_features``: the 15 action names (+ ``extra``, e.g. ``("gripper.cmd",)``), float."""
    return dict.fromkeys(tuple(ACTION_NAMES) + tuple(extra), float)
