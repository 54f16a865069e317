"""Input validation for the geometry functions.

Every public function validates its inputs (shape, finiteness, orthonormality) and raises a
``ValueError`` that names the argument and says what is expected. The checks are cheap but not
free; hot loops (the 1 kHz simulator controller, training data pipelines that already validated
their inputs) switch them off with :func:`checks_disabled` or ``set_checks(False)``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

from ._backend import backend

_ENABLED = True

#: Tolerance on ``max |R^T R - I|`` and ``|det R - 1|`` accepted as "orthonormal".
ORTHO_ATOL = 1e-4


def set_checks(enabled: bool) -> None:
    """Globally enable or disable input validation."""
    global _ENABLED
    _ENABLED = bool(enabled)


def checks_enabled() -> bool:
    return _ENABLED


@contextlib.contextmanager
def checks_disabled() -> Iterator[None]:
    """Context manager that switches validation off for a hot loop."""
    global _ENABLED
    previous = _ENABLED
    _ENABLED = False
    try:
        yield
    finally:
        _ENABLED = previous


def check_shape(x: Any, trailing: tuple[int, ...], name: str) -> None:
    """Raise if ``x`` does not end with the dimensions ``trailing``."""
    shape = tuple(x.shape)
    if len(shape) < len(trailing) or shape[len(shape) - len(trailing) :] != trailing:
        want = "(..., " + ", ".join(str(t) for t in trailing) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {shape}.")


def check_finite(x: Any, name: str) -> None:
    if not _ENABLED:
        return
    xp = backend(x)
    if not bool(xp.all(xp.isfinite(x))):
        raise ValueError(f"{name}: contains NaN or Inf values; poses and vectors must be finite.")


def check_rotation(R: Any, name: str = "R", atol: float = ORTHO_ATOL) -> None:
    """Raise unless ``R`` is a finite batch of proper rotation matrices (R^T R = I, det R = +1)."""
    check_shape(R, (3, 3), name)
    if not _ENABLED:
        return
    check_finite(R, name)
    xp = backend(R)
    err = xp.abs(xp.matmul(xp.swap(R), R) - xp.eye_like(R[..., 0], 3))
    worst = xp.to_float(err.max()) if _numel(err) else 0.0
    if worst > atol:
        raise ValueError(
            f"{name}: not orthonormal (max |R^T R - I| = {worst:.3g} > {atol:g}). "
            "Re-orthonormalise it (e.g. with rot6d_to_matrix or an SVD projection) before passing it in."
        )
    det = _det3(R, xp)
    worst_det = xp.to_float(xp.abs(det - 1.0).max()) if _numel(det) else 0.0
    if worst_det > atol:
        raise ValueError(f"{name}: determinant must be +1 (a reflection was given; max |det R - 1| = {worst_det:.3g}).")


def check_pose(g: Any, name: str = "g", atol: float = ORTHO_ATOL) -> None:
    """Raise unless ``g`` is a batch of 4x4 homogeneous SE(3) matrices."""
    check_shape(g, (4, 4), name)
    if not _ENABLED:
        return
    check_finite(g, name)
    xp = backend(g)
    bottom = g[..., 3, :]
    ref = xp.zeros_like(bottom)
    ref[..., 3] = 1.0
    if _numel(bottom) and xp.to_float(xp.abs(bottom - ref).max()) > atol:
        raise ValueError(f"{name}: last row of a homogeneous pose must be [0, 0, 0, 1].")
    check_rotation(g[..., :3, :3], f"{name} (rotation block)", atol)


def _numel(x: Any) -> int:
    n = getattr(x, "numel", None)
    if callable(n):
        return int(n())
    return int(x.size)


def _det3(R: Any, xp: Any) -> Any:
    a, b, c = R[..., 0, :], R[..., 1, :], R[..., 2, :]
    cross = xp.stack(
        [a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
         a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
         a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]],
        -1,
    )
    return xp.sum(cross * c, -1)
