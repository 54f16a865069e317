"""Is a dataset on disk the one a pipeline stage asked for? A stopped ``collect`` keeps its finished
episodes as a valid dataset, so "``meta/info.json`` exists" no longer means "complete": the
pipelines (``demo``, ``benchmark``) compare the episode count too before they reuse a dataset."""

from __future__ import annotations

import json
from pathlib import Path


def has_episodes(root: str | Path, episodes: int, features: tuple[str, ...] = ()) -> bool:
    """True if ``root`` holds a finalized LeRobot dataset with exactly ``episodes`` episodes (and every
    feature named in ``features``, e.g. a training label that an older collect did not record)."""
    info = Path(root) / "meta" / "info.json"
    try:
        meta = json.loads(info.read_text())
        return int(meta.get("total_episodes", -1)) == int(episodes) and set(features) <= set(meta.get("features", {}))
    except (OSError, ValueError):
        return False
