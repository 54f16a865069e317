"""Input checks of the peg-in-hole env, written once and shared by ``PegInHoleEnv`` (keyword
arguments, reset options) and its LeRobot ``EnvConfig`` (``--env.<field>`` flags, checked when the
config is parsed).

Every check raises :class:`~lerobot_equicontact.errors.UserError` (a ``ValueError``) with a
one-line message that starts with the field's name as the caller spells it (``image_size`` for
the env, ``--env.image_size`` for the config) and says what is accepted.

Light module: numpy and the package's name modules only (no MuJoCo, no torch, no network). The
checkpoint checks (:func:`checkpoint_source`) live in :mod:`lerobot_equicontact.reference.checkpoints`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from ..datasets.schema import EXTERNAL_CAMERAS, FPS, WRIST_CAMERAS
from ..errors import UserError
from ..reference.checkpoints import CheckpointNotFoundError, checkpoint_source

__all__ = [
    "CONTROL_FPS",
    "CheckpointNotFoundError",
    "IMAGE_SIZE_RANGE",
    "REFERENCE_CHOICES",
    "RENDER_SIZE_RANGE",
    "check_cameras",
    "check_choice",
    "check_object_references",
    "check_peg_reference",
    "check_reference_noise",
    "check_int",
    "check_number",
    "check_single_pose",
    "checkpoint_source",
    "parse_reference",
]

#: The env's control rate (Hz, :data:`~lerobot_equicontact.datasets.schema.FPS`); fixed by the
#: physics (600 Hz) / GAC (200 Hz) / policy (30 Hz) stack.
CONTROL_FPS = FPS
IMAGE_SIZE_RANGE = (16, 640)  # camera observations, pixels (square)
RENDER_SIZE_RANGE = (16, 4096)  # env.render() frames, pixels (square)
REFERENCE_CHOICES = ("ground_truth", "noisy", "registration", "diffedf:<checkpoint dir or Hub id user/name>")
POINT_CLOUD_REFERENCES = ("registration", "diffedf")
EMBODIMENTS = ("arm", "floating")  # torque-controlled Panda or a floating tool
CONTROLLERS = ("gac", "stiff")
ACTION_TYPES = ("pose_gains", "pose")  # [pose, 6 gains] or [pose] with the env's fixed gains
PEG_SHAPES = ("square", "round")
RENDER_MODES = ("rgb_array",)
MAX_CLEARANCE = 0.01  # m, total (hole width - peg width)


def check_int(value: Any, name: str, low: int, high: int | None = None, unit: str = "") -> int:
    """An integer in ``[low, high]`` (a float is accepted only when integral; bools are refused)."""
    rng = f"{low}..{high}" if high is not None else f">= {low}"
    unit = f" {unit}" if unit else ""
    ok = not isinstance(value, bool | str)
    if ok:
        try:
            f = float(value)
            ok = math.isfinite(f) and f == int(f)
        except (TypeError, ValueError):
            ok = False
    if not ok or int(value) < low or (high is not None and int(value) > high):
        raise UserError(f"{name}: expected an integer {rng}{unit}, got {value!r}.")
    return int(value)


def check_number(value: Any, name: str, *, low: float = 0.0, high: float | None = None, low_inclusive: bool = True,
                 unit: str = "") -> float:
    """A finite float in ``[low, high]`` (``(low, high]`` with ``low_inclusive=False``); NaN/inf refused."""
    try:
        f = float(value) if not isinstance(value, bool | str) else math.nan
    except (TypeError, ValueError):
        f = math.nan
    too_low = f < low or (not low_inclusive and f == low)
    if not math.isfinite(f) or too_low or (high is not None and f > high):
        lo = f"{'>=' if low_inclusive else '>'} {low:g}"
        rng = f"{lo} and <= {high:g}" if high is not None else lo
        unit = f" {unit}" if unit else ""
        raise UserError(f"{name}: expected a finite number {rng}{unit}, got {value!r}.")
    return f


def check_choice(value: Any, name: str, choices: Iterable[str]) -> str:
    choices = tuple(choices)
    if value not in choices:
        raise UserError(f"{name}: unknown {value!r}; choose one of {', '.join(repr(c) for c in choices)}.")
    return value


def check_cameras(value: Any, name: str) -> tuple[str, ...]:
    """Camera names, each known and listed once."""
    allowed = WRIST_CAMERAS + EXTERNAL_CAMERAS
    cams = (value,) if isinstance(value, str) else tuple(value)
    for cam in cams:
        if cam not in allowed:
            raise UserError(f"{name}: unknown camera {cam!r}; choose from {', '.join(repr(c) for c in allowed)}.")
    dup = sorted({c for c in cams if cams.count(c) > 1})
    if dup:
        raise UserError(f"{name}: camera {dup[0]!r} is listed twice; give each camera once.")
    return cams


def check_reference_noise(value: Any, name: str) -> tuple[float, float]:
    """``(position noise m >= 0, rotation noise deg in [0, 180])`` of the ``"noisy"`` reference."""
    try:
        pos, rot = value
    except (TypeError, ValueError):
        raise UserError(f"{name}: expected (position noise in m, rotation noise in deg), got {value!r}.") from None
    return (check_number(pos, f"{name}[0] (position noise)", unit="m"),
            check_number(rot, f"{name}[1] (rotation noise)", high=180.0, unit="deg"))


def check_single_pose(value: Any, name: str) -> np.ndarray:
    """One 4x4 rigid transform (rotation block orthonormal with det +1, last row ``[0, 0, 0, 1]``)."""
    from .. import geometry as geo

    try:
        g = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise UserError(f"{name}: expected one 4x4 homogeneous pose (numbers), got {type(value).__name__}: {e}.") from None
    if g.shape != (4, 4):
        hint = " (a batch: pass one pose per reset)" if g.ndim > 2 and g.shape[-2:] == (4, 4) else ""
        raise UserError(f"{name}: expected one 4x4 homogeneous pose [[R, p], [0, 0, 0, 1]], got shape {g.shape}{hint}.")
    try:
        geo.check_pose(g, name)
    except UserError:
        raise
    except ValueError as e:
        raise UserError(f"{e} Pass a rigid transform [[R, p], [0, 0, 0, 1]] (R a rotation, metres).") from None
    return g


def parse_reference(value: Any, name: str) -> tuple[str, str | None]:
    """``(kind, checkpoint)`` of a reference string; ``checkpoint`` only for ``"diffedf:<...>"``.

    ``kind`` is one of ``ground_truth``, ``noisy``, ``registration``, ``diffedf``.
    """
    choices = ", ".join(repr(c) for c in REFERENCE_CHOICES)
    if not isinstance(value, str):
        raise UserError(f"{name}: expected one of {choices} or a ReferenceProvider, got {value!r}.")
    if value in ("ground_truth", "noisy", "registration"):
        return value, None
    kind, sep, checkpoint = value.partition(":")
    if kind.strip() == "diffedf":
        if not checkpoint.strip():
            raise UserError(
                f"{name}: {value!r} names no checkpoint; use diffedf:<checkpoint>, a checkpoint directory "
                "(diffedf:./edf) or a Hub repo id (diffedf:user/name); train one with `lerobot-equicontact train-edf --output-dir DIR`."
            )
        return "diffedf", checkpoint.strip()
    raise UserError(f"{name}: unknown reference {value!r}; choose one of {choices}.")


def check_peg_reference(value: Any, name: str) -> str:
    """The checkpoint of a peg provider: ``"diffedf:<checkpoint>"`` (only Diff-EDF estimates the peg)."""
    kind, checkpoint = parse_reference(value, name)
    if kind != "diffedf":
        raise UserError(f"{name}: only a Diff-EDF model estimates the free peg; use diffedf:<checkpoint> "
                        "(train one with `lerobot-equicontact train-edf --object peg --output-dir DIR`), got {value!r}.")
    return checkpoint


def check_object_references(point_cloud: bool, peg_reference: Any, task_cls: Any, name: str, peg_name: str) -> None:
    """The rule pairing the two providers: a point-cloud ``reference`` (``point_cloud``) estimates the
    task's :attr:`Task.reference_objects`, the peg by ``peg_reference`` (required then, refused otherwise)."""
    if not point_cloud:
        if peg_reference is not None:
            raise UserError(f"{peg_name}: only used with a point-cloud {name} ('registration' or 'diffedf:<checkpoint>'); "
                            f"drop it, or set {name} to one of them.")
        return
    objects = task_cls.reference_objects
    if not objects:
        raise UserError(f"{name}: task={task_cls.name!r} needs a provider of its own reference frame ('ground_truth' or "
                        "'noisy'); the point-cloud providers estimate the platform and the peg, not this task's frame.")
    if "peg" in objects and peg_reference is None:
        raise UserError(f"{peg_name}: task={task_cls.name!r} estimates the free peg from point clouds; give {peg_name}="
                        "diffedf:<checkpoint> (train one with `lerobot-equicontact train-edf --object peg --output-dir DIR`), "
                        f"or set {name}=ground_truth.")
    if "peg" not in objects and peg_reference is not None:
        raise UserError(f"{peg_name}: task={task_cls.name!r} has no free peg to estimate; drop it.")
