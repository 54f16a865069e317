"""Joint-space sources for the converter: world end-effector poses by forward kinematics (pinocchio).

Most LeRobot datasets store joint positions. Given the arm's URDF and the name of its
end-effector frame, :class:`JointSpaceSource` turns

* ``joint_key`` (measured joint positions, first ``nq`` entries) into the world EE pose
  ``observation.state`` = ``[p, rot6d]`` (9),
* ``action_joint_key`` (commanded joint positions) into the desired world pose ``action[:9]``,
  completed with constant linear ``gains`` (6) — joint-space recordings carry no admittance gains,
* the reference frame from the source's ``observation.reference_pose`` if it has one, else a
  fixed ``reference_pose`` (like the authors' real-robot config, a constant per setup),

and hands these world columns to :func:`..convert.convert_dataset`. A source without
``observation.wrench`` converts to the GCEV-only state (6). Poses are expressed in the URDF's
root frame ("world").
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import geometry as geo
from ..errors import UserError
from . import schema
from .convert import DatasetConversionError, _fixed_list_to_numpy


def _floats(text: str, n: int, name: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in str(text).split(",")], dtype=np.float64)
    except ValueError:
        raise UserError(f"{name}: expected {n} comma-separated numbers, got {text!r}.") from None
    if values.shape != (n,) or not np.all(np.isfinite(values)):
        raise UserError(f"{name}: expected {n} finite comma-separated numbers, got {text!r}.")
    return values


@dataclass
class JointSpaceSource:
    """Forward-kinematics adapter (a ``source_transform`` for :func:`convert_dataset`)."""

    urdf: str | Path
    ee_frame: str
    joint_key: str = schema.STATE
    action_joint_key: str = schema.ACTION
    reference_pose: np.ndarray | None = None  # (4, 4) world pose, used when the source has none
    gains: np.ndarray = None  # (6,) linear gains

    def __post_init__(self) -> None:
        import pinocchio as pin

        self._pin = pin
        self.gains = np.full(6, 1000.0) if self.gains is None else np.asarray(self.gains, dtype=np.float64)
        if self.gains.shape != (6,) or not np.all(self.gains > 0):
            raise UserError(f"--gains: expected 6 positive linear gains (N/m, N*m/rad), got {self.gains.tolist()}.")
        if self.reference_pose is not None:
            try:
                geo.check_pose(self.reference_pose, "--reference-pose")
            except ValueError as e:
                raise UserError(str(e)) from None
        path = Path(self.urdf)
        if not path.is_file():
            raise UserError(f"--urdf: no such file {path}; pass the URDF of the arm whose joint positions the dataset stores.")
        try:
            self.model = pin.buildModelFromUrdf(str(path))
        except Exception as e:  # pinocchio's parser errors are plain ValueError/RuntimeError
            first = (str(e).strip().splitlines() or [type(e).__name__])[0]
            raise UserError(f"--urdf: {path} is not a URDF pinocchio can load ({first}).") from e
        self.data = self.model.createData()
        if not self.model.existFrame(self.ee_frame):
            names = [f.name for f in self.model.frames]
            raise UserError(f"--ee-frame: {self.ee_frame!r} is not a frame of {path.name} (frames: {names}).")
        self.frame_id = self.model.getFrameId(self.ee_frame)

    @classmethod
    def from_cli(cls, urdf: str, ee_frame: str, joint_key: str, action_joint_key: str, reference_pose: str | None, gains: str) -> "JointSpaceSource":
        ref = None
        if reference_pose is not None:
            v = _floats(reference_pose, 6, "--reference-pose (x,y,z,rx,ry,rz)")
            ref = geo.pos_rotvec_to_pose(v)
        return cls(urdf, ee_frame, joint_key, action_joint_key, ref, _floats(gains, 6, "--gains"))

    def forward_kinematics(self, q: np.ndarray) -> np.ndarray:
        """Joint positions ``(N, >= nq)`` -> world EE poses ``(N, 4, 4)`` of ``ee_frame``."""
        pin, model, data = self._pin, self.model, self.data
        q = np.asarray(q, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] < model.nq:
            raise DatasetConversionError(f"joint positions: expected (N, >= {model.nq}) for the URDF's {model.nq} joints, got {q.shape}.")
        out = np.empty((len(q), 4, 4))
        for i, qi in enumerate(q[:, : model.nq]):
            pin.framesForwardKinematics(model, data, qi)
            out[i] = data.oMf[self.frame_id].homogeneous
        return out

    def __call__(self, meta: Any, root: Path) -> tuple[dict, Any]:
        feats = dict(meta.features)
        for key in (self.joint_key, self.action_joint_key):
            if key not in feats:
                raise DatasetConversionError(f"{key}: joint-space source lacks this feature (pass --joint-key / --action-joint-key).")
            if feats[key]["shape"][0] < self.model.nq:
                raise DatasetConversionError(f"{key}: has {feats[key]['shape'][0]} entries, the URDF has {self.model.nq} joints.")
        has_ref = schema.REFERENCE_POSE in feats
        if not has_ref and self.reference_pose is None:
            raise DatasetConversionError(
                f"{schema.REFERENCE_POSE}: the joint-space source has no reference frame; pass --reference-pose x,y,z,rx,ry,rz "
                "(the hole/platform frame in the URDF's root frame)."
            )
        dims = {k: feats[k]["shape"][0] for k in (self.joint_key, self.action_joint_key)}
        world = {k: v for k, v in feats.items() if k not in (self.joint_key, self.action_joint_key)}
        world[schema.STATE] = {"dtype": "float32", "shape": [schema.WORLD_POSE_DIM], "names": None}
        world[schema.ACTION] = {"dtype": "float32", "shape": [schema.WORLD_ACTION_DIM], "names": None}
        world.setdefault(schema.REFERENCE_POSE, {"dtype": "float32", "shape": [schema.WORLD_POSE_DIM], "names": None})
        has_wrench = schema.WRENCH in feats

        def columns(table: Any) -> dict[str, np.ndarray]:
            q = _fixed_list_to_numpy(table.column(self.joint_key), dims[self.joint_key])
            qa = _fixed_list_to_numpy(table.column(self.action_joint_key), dims[self.action_joint_key])
            n = len(q)
            with geo.checks_disabled():
                cols = {
                    schema.STATE: geo.pose_to_pos_rot6d(self.forward_kinematics(q)),
                    schema.ACTION: np.concatenate([geo.pose_to_pos_rot6d(self.forward_kinematics(qa)), np.tile(self.gains, (n, 1))], -1),
                }
                if has_ref:
                    cols[schema.REFERENCE_POSE] = _fixed_list_to_numpy(table.column(schema.REFERENCE_POSE), schema.WORLD_POSE_DIM)
                else:
                    cols[schema.REFERENCE_POSE] = np.tile(geo.pose_to_pos_rot6d(self.reference_pose), (n, 1))
            if has_wrench:
                cols[schema.WRENCH] = _fixed_list_to_numpy(table.column(schema.WRENCH), schema.WRENCH_DIM)
            return cols

        return world, columns
