"""World-frame dataset views for the paper's baselines (Table "Benchmark Results").

Both views are slices of the same world-frame dataset (``datasets/schema.py``; the parts are
located by name, as the converter does, :func:`lerobot_equicontact.datasets.convert.world_source`),
written as a new LeRobot dataset: videos, tasks and episode metadata copied byte for byte, the
changed columns' per-episode and global statistics recomputed with LeRobot's
``compute_episode_stats`` / ``aggregate_stats``. The reference pose is not part of either view (a
baseline policy never sees it); other features are carried over unchanged.

* ``world_pose`` (ACT w/o GAC, ACT w/ GAC): ``observation.state`` = world EE pose ``[p, rot6d]`` (9),
  ``action`` = desired world pose ``[p_d, rot6d_d]`` (9, gains dropped).
* ``world_pose_wrench`` (CompACT): ``observation.state`` = ``[p, rot6d, f, m]`` (15),
  ``action`` = the recorded world action ``[p_d, rot6d_d, K]`` (15).

Extra named action columns of the source (e.g. ``gripper.cmd``) follow, unchanged, in both views.
These are the ``agent_pos`` (+ ``wrench``) contract of the env under ``lerobot-eval``
(``--env.policy_frame=world`` / ``world_wrench``). The EE-frame view of EquiContact is
``datasets/convert.py`` (``convert --target ee``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import UserError
from . import schema
from .convert import (
    DatasetConversionError,
    WorldSource,
    _copy_static_files,
    load_source_metadata,
    open_source_dataset,
    removed_on_failure,
    source_and_output_roots,
    staged_output,
    world_source,
)

TARGETS = ("world_pose", "world_pose_wrench")


def view_columns(target: str, parts: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The new ``observation.state`` and ``action`` columns of view ``target`` from the world parts
    (:meth:`WorldSource.columns`: ``pose``, ``wrench``, ``action``, ``action_extra``; arrays ``(N, d)``)."""
    extra = parts.get("action_extra")
    extra = extra if extra is not None else np.zeros((len(parts["pose"]), 0))
    if target == "world_pose":
        return {schema.STATE: parts["pose"],
                schema.ACTION: np.concatenate([parts["action"][:, : schema.WORLD_POSE_DIM], extra], axis=1)}
    if target == "world_pose_wrench":
        return {schema.STATE: np.concatenate([parts["pose"], parts["wrench"]], axis=1),
                schema.ACTION: np.concatenate([parts["action"], extra], axis=1)}
    raise UserError(f"--target: expected one of {TARGETS} for a baseline view, got {target!r}.")


def view_features(target: str, features: dict[str, dict]) -> tuple[dict[str, dict], WorldSource]:
    """LeRobot feature dict of view ``target`` from the world dataset's ``features``, and where the
    world parts are stored. Raises a ``DatasetConversionError`` (a ``UserError``) naming what is missing."""
    if target not in TARGETS:
        raise UserError(f"--target: expected one of {TARGETS} for a baseline view, got {target!r}.")
    source = world_source(features)
    extra = list(source.extra_action_names)
    if target == "world_pose":
        state_names, action_names = list(schema.POSE_NAMES), list(schema.POSE_NAMES) + extra
    else:
        state_names, action_names = list(schema.POSE_NAMES + schema.WRENCH_NAMES), list(schema.ACTION_NAMES) + extra
    out: dict[str, dict] = {}
    for key, ft in features.items():
        if key == schema.STATE:
            out[key] = {"dtype": "float32", "shape": [len(state_names)], "names": state_names}
        elif key == schema.ACTION:
            out[key] = {"dtype": "float32", "shape": [len(action_names)], "names": action_names}
        elif key not in source.replaced:
            out[key] = json.loads(json.dumps(ft))
    return out, source


def make_baseline_view(
    target: str,
    repo_id: str,
    output_repo_id: str,
    root: str | Path | None = None,
    output_root: str | Path | None = None,
    expected_fps: int | None = schema.FPS,
) -> Path:
    """Write view ``target`` of the world dataset ``repo_id`` (at ``root``) to ``output_root``; return it.

    ``output_root`` defaults to ``$HF_LEROBOT_HOME/<output_repo_id>``; it must not exist and must lie
    outside the source (the converter's checks, one-line ``UserError`` messages). Written to a temporary
    sibling first and renamed when it opens as a ``LeRobotDataset`` with the source's frames.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq
    from lerobot.datasets.compute_stats import aggregate_stats, compute_episode_stats
    from lerobot.datasets.io_utils import write_stats
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    if target not in TARGETS:
        raise UserError(f"--target: expected one of {TARGETS} for a baseline view, got {target!r}.")
    src_root, out_root = source_and_output_roots(repo_id, root, output_repo_id, output_root)
    with removed_on_failure(None if root is not None else src_root):
        meta = load_source_metadata(repo_id, root)
        new_features, source = view_features(target, dict(meta.features))
        if expected_fps is not None and meta.fps != expected_fps:
            raise DatasetConversionError(f"fps: the source dataset runs at {meta.fps} Hz, expected {expected_fps} Hz "
                                         "(pass --any-fps, in Python expected_fps=None, to accept it).")
        src = open_source_dataset(repo_id, root, meta)
        src_root = Path(src.root)  # a Hub source lives in LeRobot's snapshot cache, not at HF_LEROBOT_HOME/<repo>
        changed = (schema.STATE, schema.ACTION)
        stale = set(changed) | set(source.replaced)

        with staged_output(out_root) as tmp:
            _copy_static_files(src_root, tmp)  # videos byte for byte, tasks, episodes (the converter's copy)
            episode_stats: dict[int, dict] = {}
            data_files = sorted((src_root / "data").glob("*/*.parquet"))
            if not data_files:
                raise DatasetConversionError(f"no data parquet files under {src_root / 'data'}.")
            for path in data_files:
                table = pq.read_table(path)
                new_cols = view_columns(target, source.columns(table))
                for key, col in new_cols.items():
                    arr = pa.FixedSizeListArray.from_arrays(pa.array(col.astype(np.float32).reshape(-1), type=pa.float32()), col.shape[1])
                    table = table.set_column(table.column_names.index(key), key, arr)
                dropped = [k for k in stale if k not in new_features and k in table.column_names]
                table = table.drop_columns(dropped)
                table = table.replace_schema_metadata(_hf_metadata(table, new_cols, dropped))
                dst = tmp / path.relative_to(src_root)
                dst.parent.mkdir(parents=True, exist_ok=True)
                pq.write_table(table, dst, compression="snappy")
                ep = table.column("episode_index").to_numpy()
                for e in np.unique(ep):
                    m = ep == e
                    episode_stats[int(e)] = compute_episode_stats({k: v[m] for k, v in new_cols.items()}, {k: new_features[k] for k in changed})
            for path in sorted((src_root / "meta" / "episodes").glob("*/*.parquet")):
                table = pq.read_table(path)
                table = table.select([n for n in table.column_names if not (n.startswith("stats/") and n.split("/")[1] in stale)])
                eps = table.column("episode_index").to_pylist()
                for key in changed:
                    for stat in episode_stats[int(eps[0])][key]:
                        values = [np.asarray(episode_stats[int(e)][key][stat]).reshape(-1).tolist() for e in eps]
                        typ = pa.list_(pa.int64()) if stat == "count" else pa.list_(pa.float64())
                        table = table.append_column(f"stats/{key}/{stat}", pa.array(values, type=typ))
                pq.write_table(table, tmp / path.relative_to(src_root))
            stats = {k: v for k, v in (src.meta.stats or {}).items() if k in new_features and k not in changed}
            stats.update(aggregate_stats([episode_stats[e] for e in sorted(episode_stats)]))
            write_stats(stats, tmp)
            info = json.loads((src_root / "meta" / "info.json").read_text())
            info["features"] = new_features
            (tmp / "meta" / "info.json").write_text(json.dumps(info, indent=4))
            check = LeRobotDataset(output_repo_id, root=tmp)
            if check.meta.total_frames != src.meta.total_frames:
                raise DatasetConversionError("baseline view does not have the source's number of frames.")
    return out_root


def _hf_metadata(table, new_cols: dict[str, np.ndarray], dropped=()) -> dict:
    """The ``huggingface`` schema metadata with the changed columns' lengths updated, dropped ones removed."""
    meta = dict(table.schema.metadata or {})
    if b"huggingface" in meta:
        hf = json.loads(meta[b"huggingface"])
        feats = hf.get("info", {}).get("features", {})
        for key, col in new_cols.items():
            feats[key] = {"feature": {"dtype": "float32", "_type": "Value"}, "length": int(col.shape[1]), "_type": "List"}
        for key in dropped:
            feats.pop(key, None)
        hf.pop("fingerprint", None)
        meta[b"huggingface"] = json.dumps(hf).encode()
    return meta
