"""From ``lerobot-record``'s layout to the project's world-frame schema.

``lerobot-record`` concatenates every scalar a robot observes into one ``observation.state``
(it cannot write other vector features), so a recording on ``equicontact_sim`` has

==============================  ====  ==================================================
``observation.state``           24    ``[pose (9), wrench (6), ref_pose (9)]``, names in info.json
``observation.images.<cam>``          as in the schema
``action``                      15    exactly the schema's action (same names as ``collect``)
==============================  ====  ==================================================

:func:`split_recorded_state` rewrites such a dataset into the schema of
:mod:`lerobot_equicontact.datasets.schema` (``observation.state`` 9, ``observation.wrench`` 6,
``observation.reference_pose`` 9), slicing the data, the global stats and the per-episode stats
(every statistic LeRobot stores is per dimension, so slicing is exact). Videos are copied
unchanged (no re-encoding).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from ..datasets import schema
from ..teleop.action_keys import OBSERVATION_STATE_KEYS, POSE_KEYS, WRENCH_KEYS

#: target key -> (slice of the recorded 24-vector, names)
SPLIT: dict[str, tuple[slice, list[str]]] = {
    schema.STATE: (slice(0, 9), list(POSE_KEYS)),
    schema.WRENCH: (slice(9, 15), list(WRENCH_KEYS)),
    schema.REFERENCE_POSE: (slice(15, 24), list(POSE_KEYS)),
}


def is_recorded_layout(info_or_root) -> bool:
    """True if a dataset (its ``meta/info.json`` dict, or its root) has the 24-dim recorded state."""
    info = _read_info(Path(info_or_root)) if not isinstance(info_or_root, dict) else info_or_root
    state = info["features"].get(schema.STATE, {})
    return list(state.get("names") or []) == list(OBSERVATION_STATE_KEYS)


def _read_info(root: Path) -> dict:
    path = root / "meta" / "info.json"
    if not path.is_file():
        raise FileNotFoundError(f"{root}: no meta/info.json, not a LeRobot dataset root.")
    return json.loads(path.read_text())


def _split_vector(values) -> dict[str, np.ndarray]:
    v = np.asarray(values)
    return {key: v[..., sl] for key, (sl, _) in SPLIT.items()}


def split_recorded_state(src_root: str | Path, dst_root: str | Path) -> Path:
    """Write a copy of a recorded dataset at ``dst_root`` with the project's world-frame schema.

    Raises ``ValueError`` if ``src_root`` is not an ``equicontact_sim`` recording (state names
    differ) and ``FileExistsError`` if ``dst_root`` exists. Returns ``dst_root``.
    """
    import datasets
    import pandas as pd
    import pyarrow.parquet as pq
    from lerobot.datasets.feature_utils import get_hf_features_from_features

    src, dst = Path(src_root), Path(dst_root)
    info = _read_info(src)
    if not is_recorded_layout(info):
        names = info["features"].get(schema.STATE, {}).get("names")
        raise ValueError(
            f"{src}: observation.state names are {names}, not the 24 names of an equicontact_sim "
            f"recording ({list(OBSERVATION_STATE_KEYS)}); nothing to split."
        )
    if dst.exists():
        raise FileExistsError(f"{dst} exists; choose a new output directory.")
    shutil.copytree(src, dst)

    features = dict(info["features"])
    state_ft = features.pop(schema.STATE)
    for key, (sl, names) in SPLIT.items():
        features[key] = {**state_ft, "shape": [len(names)], "names": names}
    info["features"] = features
    # info.json stores shapes as lists; LeRobot's helper expects tuples (as after load_info)
    hf_features = get_hf_features_from_features({k: {**v, "shape": tuple(v["shape"])} for k, v in features.items()})

    for path in sorted((dst / "data").glob("*/*.parquet")):
        df = pd.read_parquet(path)
        parts = _split_vector(np.stack(df.pop(schema.STATE).to_numpy()).astype(np.float32))
        for key, arr in parts.items():
            df[key] = list(arr)
        columns = {name: df[name].tolist() for name in hf_features if name in df}
        table = datasets.Dataset.from_dict(columns, features=hf_features, split="train").with_format("arrow")[:]
        pq.write_table(table, path, compression="snappy")

    prefix = f"stats/{schema.STATE}/"
    for path in sorted((dst / "meta" / "episodes").glob("*/*.parquet")):
        df = pd.read_parquet(path)
        new_columns = {}
        for col in [c for c in df.columns if c.startswith(prefix)]:
            stat = col[len(prefix):]
            values = df.pop(col)
            for key, (sl, _) in SPLIT.items():
                new_columns[f"stats/{key}/{stat}"] = [v if stat == "count" else np.asarray(v)[sl] for v in values]
        df = pd.concat([df, pd.DataFrame(new_columns, index=df.index)], axis=1)
        datasets.Dataset.from_pandas(df, preserve_index=False).to_parquet(str(path))

    stats_path = dst / "meta" / "stats.json"
    stats = json.loads(stats_path.read_text())
    state_stats = stats.pop(schema.STATE)
    for key, (sl, _) in SPLIT.items():
        stats[key] = {stat: (v if stat == "count" else np.asarray(v)[sl].tolist()) for stat, v in state_stats.items()}
    stats_path.write_text(json.dumps(stats, indent=4))
    (dst / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    return dst


def assign_paper_prompts(root: str | Path, prompt_set: str = "pih_place", seed: int = 0,
                         repo_id: str = "local/recording") -> list[str]:
    """Give each episode a task string from the paper's prompt list (in place, LeRobot's
    ``modify_tasks``): episode ``k`` gets :func:`lerobot_equicontact.prompts.prompt_for_episode`
    ``(k, prompt_set, seed)``. Returns the per-episode prompts.

    ``lerobot-record`` writes one ``--dataset.single_task`` for a whole session; G-CompACT trains
    on per-episode strings of the paper's list, so run this after recording.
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


def finish_recording(src_root: str | Path, dst_root: str | Path, prompt_set: str | None = "pih_place",
                     seed: int = 0) -> Path:
    """:func:`split_recorded_state` then (unless ``prompt_set`` is None) :func:`assign_paper_prompts`."""
    dst = split_recorded_state(src_root, dst_root)
    if prompt_set is not None:
        assign_paper_prompts(dst, prompt_set, seed)
    return dst


def world_layout_root(root: str | Path, work_dir: str | Path) -> Path:
    """``root`` if it already has the world-frame schema, else a split copy under ``work_dir``.

    For readers of world-frame datasets (e.g. ``convert``) that should also accept raw
    ``lerobot-record`` sessions on ``equicontact_sim``.
    """
    root = Path(root)
    if not is_recorded_layout(root):
        return root
    return split_recorded_state(root, Path(work_dir) / f"{root.name}_world")
