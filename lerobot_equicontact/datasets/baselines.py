"""World-frame dataset views for the paper's baselines (Table "Benchmark Results").

Both views are slices of the same world-frame dataset (``datasets/schema.py``), written as a new
LeRobot dataset: videos, tasks and episode metadata copied byte for byte, the changed columns'
per-episode and global statistics recomputed with LeRobot's ``compute_episode_stats`` /
``aggregate_stats``. The other columns (wrench, reference pose) are kept unchanged; a policy uses
only the features it is configured for (ACT reads ``observation.state`` and the images).

* ``world_pose`` (ACT w/o GAC, ACT w/ GAC): ``observation.state`` = world EE pose ``[p, rot6d]`` (9,
  unchanged), ``action`` = desired world pose ``[p_d, rot6d_d]`` = ``action[:9]`` (gains dropped).
* ``world_pose_wrench`` (CompACT): ``observation.state`` = ``[p, rot6d, f, m]`` (15) =
  ``concat(observation.state, observation.wrench)``, ``action`` = the recorded world action
  ``[p_d, rot6d_d, K]`` (15, unchanged).

The EE-frame view of EquiContact is ``datasets/convert.py`` (``convert --target ee``).
"""

from __future__ import annotations

import json
import shutil
import uuid
from pathlib import Path
from typing import Any

import numpy as np

from . import schema
from .convert import _copy_static_files

TARGETS = ("world_pose", "world_pose_wrench")


def view_columns(target: str, state: np.ndarray, wrench: np.ndarray, action: np.ndarray) -> dict[str, np.ndarray]:
    """The new ``observation.state`` and ``action`` columns of view ``target`` (arrays ``(N, d)``)."""
    if target == "world_pose":
        return {schema.STATE: state, schema.ACTION: action[:, : schema.WORLD_POSE_DIM]}
    if target == "world_pose_wrench":
        return {schema.STATE: np.concatenate([state, wrench], axis=1), schema.ACTION: action}
    raise ValueError(f"target: expected one of {TARGETS}, got {target!r}.")


def view_features(target: str, features: dict[str, dict]) -> dict[str, dict]:
    """LeRobot feature dict of view ``target`` from the world dataset's ``features``."""
    for key, dim in ((schema.STATE, schema.WORLD_POSE_DIM), (schema.WRENCH, schema.WRENCH_DIM), (schema.ACTION, schema.WORLD_ACTION_DIM)):
        if key not in features:
            raise ValueError(f"source dataset has no '{key}' feature; expected a world-frame dataset (datasets/schema.py).")
        if tuple(features[key]["shape"]) != (dim,):
            raise ValueError(f"source feature '{key}': expected shape ({dim},), got {tuple(features[key]['shape'])}; "
                             "expected a world-frame dataset recorded by `lerobot-equicontact collect`.")
    out = json.loads(json.dumps(features))
    names = list(features[schema.STATE].get("names") or [f"pose_{i}" for i in range(9)])
    if target == "world_pose":
        out[schema.ACTION]["shape"] = [schema.WORLD_POSE_DIM]
        act_names = features[schema.ACTION].get("names")
        out[schema.ACTION]["names"] = list(act_names[: schema.WORLD_POSE_DIM]) if act_names else None
    elif target == "world_pose_wrench":
        out[schema.STATE]["shape"] = [schema.WORLD_POSE_DIM + schema.WRENCH_DIM]
        w_names = list(features[schema.WRENCH].get("names") or [f"wrench_{i}" for i in range(6)])
        out[schema.STATE]["names"] = names + w_names
    else:
        raise ValueError(f"target: expected one of {TARGETS}, got {target!r}.")
    return out


def make_baseline_view(
    target: str,
    repo_id: str,
    output_repo_id: str,
    root: str | Path | None = None,
    output_root: str | Path | None = None,
) -> Path:
    """Write view ``target`` of the world dataset ``repo_id`` (at ``root``) to ``output_root``; return it.

    ``output_root`` defaults to ``$HF_LEROBOT_HOME/<output_repo_id>`` and must not exist. Written to a
    temporary sibling first and renamed when it opens as a ``LeRobotDataset`` with the source's frames.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq
    from lerobot.datasets.compute_stats import aggregate_stats, compute_episode_stats
    from lerobot.datasets.io_utils import write_stats
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.utils.constants import HF_LEROBOT_HOME

    out_root = Path(output_root) if output_root is not None else HF_LEROBOT_HOME / output_repo_id
    if out_root.exists():
        raise FileExistsError(f"output root {out_root} already exists; choose another output root or remove it.")
    src = LeRobotDataset(repo_id, root=root)
    src_root = Path(src.root)
    new_features = view_features(target, dict(src.meta.features))
    changed = (schema.STATE, schema.ACTION)

    out_root.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_root.parent / f".{out_root.name}.partial-{uuid.uuid4().hex[:8]}"

    try:
        _copy_static_files(src_root, tmp)  # videos byte for byte, tasks, episodes (the converter's copy)
        episode_stats: dict[int, dict] = {}
        data_files = sorted((src_root / "data").glob("*/*.parquet"))
        if not data_files:
            raise ValueError(f"no data parquet files under {src_root / 'data'}.")
        for path in data_files:
            table = pq.read_table(path)
            cols = {k: _column(table, k, d) for k, d in ((schema.STATE, 9), (schema.WRENCH, 6), (schema.ACTION, 15))}
            new_cols = view_columns(target, cols[schema.STATE], cols[schema.WRENCH], cols[schema.ACTION])
            for key, col in new_cols.items():
                arr = pa.FixedSizeListArray.from_arrays(pa.array(col.astype(np.float32).reshape(-1), type=pa.float32()), col.shape[1])
                table = table.set_column(table.column_names.index(key), key, arr)
            table = table.replace_schema_metadata(_hf_metadata(table, new_cols))
            dst = tmp / path.relative_to(src_root)
            dst.parent.mkdir(parents=True, exist_ok=True)
            pq.write_table(table, dst, compression="snappy")
            ep = table.column("episode_index").to_numpy()
            for e in np.unique(ep):
                m = ep == e
                episode_stats[int(e)] = compute_episode_stats({k: v[m] for k, v in new_cols.items()}, {k: new_features[k] for k in changed})
        for path in sorted((src_root / "meta" / "episodes").glob("*/*.parquet")):
            table = pq.read_table(path)
            table = table.select([n for n in table.column_names if not (n.startswith("stats/") and n.split("/")[1] in changed)])
            eps = table.column("episode_index").to_pylist()
            for key in changed:
                for stat in episode_stats[int(eps[0])][key]:
                    values = [np.asarray(episode_stats[int(e)][key][stat]).reshape(-1).tolist() for e in eps]
                    typ = pa.list_(pa.int64()) if stat == "count" else pa.list_(pa.float64())
                    table = table.append_column(f"stats/{key}/{stat}", pa.array(values, type=typ))
            pq.write_table(table, tmp / path.relative_to(src_root))
        stats = {k: v for k, v in (src.meta.stats or {}).items() if k not in changed}
        stats.update(aggregate_stats([episode_stats[e] for e in sorted(episode_stats)]))
        write_stats(stats, tmp)
        info = json.loads((src_root / "meta" / "info.json").read_text())
        info["features"] = new_features
        (tmp / "meta" / "info.json").write_text(json.dumps(info, indent=4))
        check = LeRobotDataset(output_repo_id, root=tmp)
        if check.meta.total_frames != src.meta.total_frames:
            raise ValueError("baseline view does not have the source's number of frames.")
        tmp.rename(out_root)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_root


def _column(table: Any, key: str, dim: int) -> np.ndarray:
    arr = table.column(key).combine_chunks()
    values = arr.flatten().to_numpy(zero_copy_only=False)
    if values.size != len(arr) * dim:
        raise ValueError(f"column '{key}' has rows that are not {dim}-vectors.")
    return values.reshape(len(arr), dim).astype(np.float64)


def _hf_metadata(table: Any, new_cols: dict[str, np.ndarray]) -> dict:
    """The ``huggingface`` schema metadata with the changed columns' lengths updated."""
    meta = dict(table.schema.metadata or {})
    if b"huggingface" in meta:
        hf = json.loads(meta[b"huggingface"])
        feats = hf.get("info", {}).get("features", {})
        for key, col in new_cols.items():
            feats[key] = {"feature": {"dtype": "float32", "_type": "Value"}, "length": int(col.shape[1]), "_type": "List"}
        hf.pop("fingerprint", None)
        meta[b"huggingface"] = json.dumps(hf).encode()
    return meta
