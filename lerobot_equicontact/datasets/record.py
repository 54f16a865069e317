"""Writing world-frame LeRobotDatasets (v3.0) with the schema of :mod:`.schema`.

Used by ``lerobot-equicontact collect`` (scripted-expert demonstrations in the simulator) and by
tests on synthetic episodes. It goes through LeRobot's own writer
(``LeRobotDataset.create / add_frame / save_episode / finalize``), so stats, video encoding and
metadata are LeRobot's.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import schema


def world_features(
    cameras: Sequence[str] = schema.WRIST_CAMERAS,
    image_size: int | tuple[int, int] = 128,
    use_videos: bool = True,
) -> dict[str, dict[str, Any]]:
    """LeRobot feature spec of a world-frame dataset (``observation.state`` 9, wrench 6, ...)."""
    h, w = (image_size, image_size) if isinstance(image_size, int) else image_size
    pose_names = ["x", "y", "z", "r11", "r21", "r31", "r12", "r22", "r32"]
    feats: dict[str, dict[str, Any]] = {
        schema.STATE: {"dtype": "float32", "shape": (schema.WORLD_POSE_DIM,), "names": pose_names},
        schema.WRENCH: {"dtype": "float32", "shape": (schema.WRENCH_DIM,), "names": ["fx", "fy", "fz", "mx", "my", "mz"]},
        schema.REFERENCE_POSE: {"dtype": "float32", "shape": (schema.WORLD_POSE_DIM,), "names": pose_names},
        schema.ACTION: {
            "dtype": "float32",
            "shape": (schema.WORLD_ACTION_DIM,),
            "names": pose_names + ["kp_x", "kp_y", "kp_z", "kr_x", "kr_y", "kr_z"],
        },
    }
    for cam in cameras:
        feats[schema.image_key(cam)] = {
            "dtype": "video" if use_videos else "image",
            "shape": (h, w, 3),
            "names": ["height", "width", "channels"],
        }
    return feats


class WorldDatasetWriter:
    """Appends episodes of world-frame frames to a new LeRobotDataset.

    ``frame`` dicts hold ``state`` (9), ``wrench`` (6), ``reference_pose`` (9), ``action`` (15)
    and ``images`` ``{camera: HxWx3 uint8}``; :meth:`add_frame` validates shapes and finiteness so
    that a bad episode fails loudly instead of being written.
    """

    def __init__(
        self,
        repo_id: str,
        root: str | Path,
        cameras: Sequence[str] = schema.WRIST_CAMERAS,
        image_size: int | tuple[int, int] = 128,
        fps: int = schema.FPS,
        robot_type: str | None = "equicontact_pih",
        use_videos: bool = True,
    ) -> None:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        self.cameras = tuple(cameras)
        self.features = world_features(self.cameras, image_size, use_videos)
        self.dataset = LeRobotDataset.create(
            repo_id=repo_id,
            fps=fps,
            features=self.features,
            root=root,
            robot_type=robot_type,
            use_videos=use_videos,
        )
        self.num_episodes = 0

    def add_frame(
        self,
        state: Any,
        wrench: Any,
        reference_pose: Any,
        action: Any,
        images: dict[str, np.ndarray],
        task: str,
    ) -> None:
        frame: dict[str, Any] = {"task": task}
        for key, value in (
            (schema.STATE, state),
            (schema.WRENCH, wrench),
            (schema.REFERENCE_POSE, reference_pose),
            (schema.ACTION, action),
        ):
            arr = np.asarray(value, dtype=np.float32).reshape(-1)
            want = self.features[key]["shape"][0]
            if arr.shape != (want,):
                raise ValueError(f"{key}: expected {want} numbers, got shape {np.shape(value)}.")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{key}: contains NaN or Inf; the episode cannot be recorded.")
            frame[key] = arr
        for cam in self.cameras:
            if cam not in images:
                raise KeyError(f"images: camera '{cam}' missing (have {sorted(images)}).")
            img = np.asarray(images[cam])
            want = tuple(self.features[schema.image_key(cam)]["shape"])
            if img.shape != want or img.dtype != np.uint8:
                raise ValueError(f"{schema.image_key(cam)}: expected uint8 {want}, got {img.dtype} {img.shape}.")
            frame[schema.image_key(cam)] = img
        self.dataset.add_frame(frame)

    def save_episode(self) -> None:
        self.dataset.save_episode()
        self.num_episodes += 1

    def discard_episode(self) -> None:
        """Drop the frames buffered since the last saved episode (e.g. a failed demonstration)."""
        if self.dataset.has_pending_frames():
            self.dataset.clear_episode_buffer()

    def finalize(self) -> None:
        self.dataset.finalize()
