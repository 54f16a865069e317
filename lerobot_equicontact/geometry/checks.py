"""Input validation for the geometry functions: the one place where its rules live.

Every public geometry function validates its inputs here and raises a ``ValueError`` whose message
starts with the function and the argument, e.g. ``act_on_wrench: F contains NaN/inf; ...`` (the
rules are listed in the package docstring). Shape checks are always on (they are a tuple
comparison); the value checks (finite, orthonormal, non-degenerate, ...) cost a reduction over the
batch and can be switched off for hot loops that already validated their inputs (the 500 Hz
simulator controller, training data pipelines) with :func:`checks_disabled` or
``set_checks(False)``. With checks off, invalid values are not detected: they give NaN or
meaningless results.

The ``name`` argument of every check is the label printed at the start of its message: the
geometry functions pass ``"<function>: <argument>"``; other callers pass their own field name.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._backend import backend, numel

_ENABLED = True

#: Tolerance on ``max |R^T R - I|`` and ``|det R - 1|`` accepted as "orthonormal".
ORTHO_ATOL = 1e-4


def set_checks(enabled: bool) -> None:
    """Globally enable or disable input validation."""
    global _ENABLED
    _ENABLED = bool(enabled)


def checks_enabled() -> bool:
    return _ENABLED


class checks_disabled:  # noqa: N801 (used like a function: ``with checks_disabled():``)
    """Context manager that switches validation off for a hot loop (a class, not a generator:
    the simulator enters it ~50 times per env step, and a ``contextlib`` generator costs several
    microseconds per use)."""

    __slots__ = ("_previous",)

    def __enter__(self) -> None:
        global _ENABLED
        self._previous = _ENABLED
        _ENABLED = False

    def __exit__(self, *exc: object) -> None:
        global _ENABLED
        _ENABLED = self._previous


def check_shape(x: Any, trailing: tuple[int, ...], name: str) -> None:
    """Raise if ``x`` does not end with the dimensions ``trailing`` (always on)."""
    shape = tuple(x.shape)
    if len(shape) < len(trailing) or shape[len(shape) - len(trailing) :] != trailing:
        want = "(..., " + ", ".join(str(t) for t in trailing) + ")"
        raise ValueError(f"{name} must have shape {want}, got {shape}.")


def check_batch(fn: str, **batch_shapes: tuple[int, ...]) -> None:
    """Raise unless the leading (batch) shapes of the arguments broadcast together (always on)."""
    shapes = list(batch_shapes.values())
    if all(s == shapes[0] for s in shapes[1:]):
        return
    try:
        np.broadcast_shapes(*shapes)
    except ValueError:
        listed = ", ".join(f"{k} {tuple(s)}" for k, s in batch_shapes.items())
        raise ValueError(
            f"{fn}: the batch dimensions of the inputs do not broadcast ({listed}); "
            "give one item per batch entry or a single item for all."
        ) from None


def check_finite(x: Any, name: str) -> None:
    """Raise if ``x`` contains NaN or +-inf."""
    if not _ENABLED:
        return
    xp = backend(x)
    if not bool(xp.all(xp.isfinite(x))):
        raise ValueError(f"{name} contains NaN/inf; poses, vectors and gains must be finite.")


def check_rotvec(w: Any, name: str) -> None:
    """Raise unless ``w`` is a finite batch of rotation vectors ``(..., 3)`` whose norm is representable.

    Entries beyond ``sqrt(max_float / 3)`` (``~7.7e153`` rad in float64, ``~1.1e19`` in float32)
    would overflow ``|w|^2`` and have no meaningful angle.
    """
    check_shape(w, (3,), name)
    if not _ENABLED or not numel(w):
        return
    xp = backend(w)
    big = xp.to_float(xp.abs(w).max())
    if big <= (xp.fmax(w) / 3.0) ** 0.5:  # False for NaN too
        return
    check_finite(w, name)
    raise ValueError(
        f"{name} is too large for a rotation vector (largest entry {big:.3g} rad, its norm overflows {w.dtype}); "
        "wrap the angle to [-pi, pi] first."
    )


def check_rotation(R: Any, name: str = "R", atol: float = ORTHO_ATOL) -> None:
    """Raise unless ``R`` is a finite batch of proper rotation matrices (R^T R = I, det R = +1)."""
    check_shape(R, (3, 3), name)
    if not _ENABLED:
        return
    check_finite(R, name)
    if type(R) is np.ndarray and R.shape == (3, 3):  # one rotation: skip the batched machinery
        worst = float(np.abs(R.T @ R - _EYE3).max())
        (a, b, c), (d, e, f), (g, h, i) = R.tolist()
        det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
        _raise_if_not_rotation(name, worst, abs(det - 1.0), atol)
        return
    xp = backend(R)
    err = xp.abs(xp.matmul(xp.swap(R), R) - xp.eye_like(R[..., 0], 3))
    worst = xp.to_float(err.max()) if numel(err) else 0.0
    det = det3(R)
    worst_det = xp.to_float(xp.abs(det - 1.0).max()) if numel(det) else 0.0
    _raise_if_not_rotation(name, worst, worst_det, atol)


_EYE3 = np.eye(3)


def _raise_if_not_rotation(name: str, worst: float, worst_det: float, atol: float) -> None:
    if worst > atol:
        raise ValueError(
            f"{name} is not orthonormal (max |R^T R - I| = {worst:.3g} > {atol:g}). "
            "Re-orthonormalise it (e.g. with rot6d_to_matrix or project_to_rotation) before passing it in."
        )
    if worst_det > atol:
        raise ValueError(
            f"{name} has determinant -1, not +1: a reflection, not a rotation (max |det R - 1| = {worst_det:.3g})."
        )


def check_pose(g: Any, name: str = "g", atol: float = ORTHO_ATOL) -> None:
    """Raise unless ``g`` is a batch of 4x4 homogeneous SE(3) matrices."""
    check_shape(g, (4, 4), name)
    if not _ENABLED:
        return
    check_finite(g, name)
    if type(g) is np.ndarray and g.shape == (4, 4):  # one pose: skip the batched machinery
        b0, b1, b2, b3 = g[3].tolist()
        bad_bottom = max(abs(b0), abs(b1), abs(b2), abs(b3 - 1.0)) > atol
    else:
        xp = backend(g)
        bottom = g[..., 3, :]
        ref = xp.zeros_like(bottom)
        ref[..., 3] = 1.0
        bad_bottom = bool(numel(bottom)) and xp.to_float(xp.abs(bottom - ref).max()) > atol
    if bad_bottom:
        raise ValueError(f"{name} has a last row other than [0, 0, 0, 1]; expected homogeneous poses [[R, p], [0, 1]].")
    check_rotation(g[..., :3, :3], f"{name} (rotation block)", atol)


def det3(R: Any) -> Any:
    """Determinant of a batch of 3x3 matrices (triple product of the rows)."""
    xp = backend(R)
    return xp.sum(cross(R[..., 0, :], R[..., 1, :]) * R[..., 2, :], -1)


def cross(a: Any, b: Any) -> Any:
    """Batched cross product of ``(..., 3)`` vectors, both backends."""
    xp = backend(a)
    return xp.stack(
        [a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
         a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
         a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]],
        -1,
    )
