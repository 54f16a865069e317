"""Is a dataset on disk the one a pipeline stage asked for? A stopped ``collect`` keeps its finished
episodes as a valid dataset, so "``meta/info.json`` exists" no longer means "complete": the
pipelines (``demo``, ``benchmark``) compare the episode count too before they reuse a dataset."""

from __future__ import annotations

import json
from pathlib import Path


def has_episodes(root: str | Path, episodes: int) -> bool:
    """True if ``root`` holds a finalized LeRobot dataset with exactly ``episodes`` episodes."""
    info = Path(root) / "meta" / "info.json"
    try:
        return int(json.loads(info.read_text()).get("total_episodes", -1)) == int(episodes)
    except (OSError, ValueError):
        return False
