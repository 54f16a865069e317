"""Writing world-frame LeRobotDatasets (v3.0) with the schema of :mod:`.schema`.

Used by ``lerobot-equicontact collect`` (scripted-expert demonstrations in the simulator) and by
tests on synthetic episodes. The feature dict is the one ``lerobot-record`` builds for the
simulated robot ``equicontact_sim`` (:func:`world_features`, through the same LeRobot functions
and the same robot feature spec), and the frames go through LeRobot's own writer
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
    extra_action_names: Sequence[str] = (),
) -> dict[str, dict[str, Any]]:
    """LeRobot feature spec of a world-frame dataset, exactly as ``lerobot-record`` builds it.

    ``action`` (15 :data:`~.schema.ACTION_NAMES` + ``extra_action_names``), ``observation.state``
    (24 :data:`~.schema.STATE_NAMES`), ``observation.images.<camera>``: LeRobot's
    ``aggregate_pipeline_dataset_features`` with its default (identity) processors, applied to the
    robot feature spec of :func:`~.schema.robot_observation_features` /
    :func:`~.schema.robot_action_features` (which ``equicontact_sim`` exposes), then
    ``combine_feature_dicts`` — the calls of ``lerobot_record.record``.
    """
    from lerobot.datasets.pipeline_features import aggregate_pipeline_dataset_features, create_initial_features
    from lerobot.processor import make_default_processors
    from lerobot.utils.feature_utils import combine_feature_dicts

    teleop_action_processor, _, robot_observation_processor = make_default_processors()
    return combine_feature_dicts(
        aggregate_pipeline_dataset_features(
            pipeline=teleop_action_processor,
            initial_features=create_initial_features(action=schema.robot_action_features(extra_action_names)),
            use_videos=use_videos,
        ),
        aggregate_pipeline_dataset_features(
            pipeline=robot_observation_processor,
            initial_features=create_initial_features(observation=schema.robot_observation_features(cameras, image_size)),
            use_videos=use_videos,
        ),
    )


class WorldDatasetWriter:
    """Appends episodes of world-frame frames to a new LeRobotDataset.

    :meth:`add_frame` takes the parts (pose 9, wrench 6, reference pose 9, action 15 + extras,
    images ``{camera: HxWx3 uint8}``), packs them into the schema's ``observation.state`` (24)
    and ``action``, and validates shapes and finiteness so that a bad episode fails loudly
    instead of being written.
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
        extra_action_names: Sequence[str] = (),
        label_dims: dict[str, int] | None = None,
    ) -> None:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        self.cameras = tuple(cameras)
        self.features = world_features(self.cameras, image_size, use_videos, extra_action_names)
        #: privileged training labels (``Task.label_dims``): ``observation.<name>`` float32 vectors
        self.label_dims = dict(label_dims or {})
        for name, dim in self.label_dims.items():
            self.features[schema.label_key(name)] = {"dtype": "float32", "shape": (dim,),
                                                     "names": [f"{name}.{i}" for i in range(dim)]}
        self.action_dim = self.features[schema.ACTION]["shape"][0]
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
        labels: dict[str, Any] | None = None,
    ) -> None:
        """``state`` is the measured world pose ``[p, rot6d]`` (9), ``action`` the 15 (+ extra) columns,
        ``labels`` one vector per name of ``label_dims`` (the writer's)."""
        parts = {}
        for label, value, want in (
            ("state (pose)", state, schema.WORLD_POSE_DIM),
            ("wrench", wrench, schema.WRENCH_DIM),
            ("reference_pose", reference_pose, schema.WORLD_POSE_DIM),
            (schema.ACTION, action, self.action_dim),
        ):
            arr = np.asarray(value, dtype=np.float32).reshape(-1)
            if arr.shape != (want,):
                raise ValueError(f"{label}: expected {want} numbers, got shape {np.shape(value)}.")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{label}: contains NaN or Inf; the episode cannot be recorded.")
            parts[label] = arr
        frame: dict[str, Any] = {
            "task": task,
            schema.STATE: np.concatenate([parts["state (pose)"], parts["wrench"], parts["reference_pose"]]),
            schema.ACTION: parts[schema.ACTION],
        }
        for cam in self.cameras:
            if cam not in images:
                raise KeyError(f"images: camera '{cam}' missing (have {sorted(images)}).")
            img = np.asarray(images[cam])
            want = tuple(self.features[schema.image_key(cam)]["shape"])
            if img.shape != want or img.dtype != np.uint8:
                raise ValueError(f"{schema.image_key(cam)}: expected uint8 {want}, got {img.dtype} {img.shape}.")
            frame[schema.image_key(cam)] = img
        labels = labels or {}
        if set(labels) != set(self.label_dims):
            raise KeyError(f"labels: expected {sorted(self.label_dims)}, got {sorted(labels)}.")
        for name, dim in self.label_dims.items():
            arr = np.asarray(labels[name], dtype=np.float32).reshape(-1)
            if arr.shape != (dim,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"{schema.label_key(name)}: expected {dim} finite numbers, got {np.shape(labels[name])}.")
            frame[schema.label_key(name)] = arr
        self.dataset.add_frame(frame)

    def save_episode(self, parallel_encoding: bool = True) -> None:
        """Write the buffered frames as one episode. ``parallel_encoding=False`` encodes the cameras'
        videos in this process (LeRobot otherwise starts one encoder process per camera)."""
        self.dataset.save_episode(parallel_encoding=parallel_encoding)
        self.num_episodes += 1

    def discard_episode(self) -> None:
        """Drop the frames buffered since the last saved episode (e.g. a failed demonstration)."""
        if self.dataset.has_pending_frames():
            self.dataset.clear_episode_buffer()

    def finalize(self) -> None:
        self.dataset.finalize()


def assign_paper_prompts(root: str | Path, prompt_set: str = "pih_place", seed: int = 0,
                         repo_id: str = "local/recording") -> list[str]:
    """Give each episode a task string from the paper's prompt list (in place, LeRobot's
    ``modify_tasks``): episode ``k`` gets :func:`lerobot_equicontact.prompts.prompt_for_episode`
    ``(k, prompt_set, seed)``, as ``collect`` does. Returns the per-episode prompts.

    Optional for ``lerobot-record`` sessions, which write one ``--dataset.single_task`` for every
    episode; G-CompACT's language conditioning sees more variety with the paper's per-episode list.
    The schema is unchanged either way.
    """
    from lerobot.datasets import LeRobotDataset
    from lerobot.datasets.dataset_tools import modify_tasks

    from ..prompts import PROMPT_SETS, prompt_for_episode

    if prompt_set not in PROMPT_SETS:
        raise ValueError(f"prompt_set: unknown {prompt_set!r}; choose one of {sorted(PROMPT_SETS)}.")
    dataset = LeRobotDataset(repo_id, root=Path(root))
    prompts = [prompt_for_episode(k, prompt_set, seed) for k in range(dataset.num_episodes)]
    modify_tasks(dataset, episode_tasks=dict(enumerate(prompts)))
    return prompts
