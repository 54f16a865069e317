"""Sharing our datasets on the Hugging Face Hub with LeRobot's own mechanisms, and their card.

* :func:`push_dataset` = ``LeRobotDataset(repo_id, root).push_to_hub(...)``: LeRobot creates the
  repo, uploads the folder (``upload_folder``), writes the README from its card template and
  creates the ``v3.0`` tag that ``LeRobotDataset(repo_id)`` requires to download. We only add
  the project's description to the card (``dataset_description`` etc. of LeRobot's template) and
  tags, so a stranger can use the data correctly without this package.
* :func:`pull_dataset` = ``LeRobotDataset(repo_id, root=..., revision=...)``.
* :func:`dataset_card_text` states the frame conventions of the two layouts we write
  (:func:`dataset_layout`): ``world`` (``collect``, and ``lerobot-record`` on ``equicontact_sim``:
  the same features) and ``ee`` (``convert``).
* :func:`add_hub_arguments` / :func:`push_from_args` for the ``collect``/``convert`` CLIs
  (``--push-to-hub``, ``--private``, ``--hub-tags``).

Policies are pushed with LeRobot's ``--policy.push_to_hub=true --policy.repo_id=...``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from . import schema

PAPER_TITLE = (
    "EquiContact: A Hierarchical SE(3) Vision-to-Force Equivariant Policy for Spatially Generalizable "
    "Contact-rich Tasks"
)
PAPER_AUTHORS = (
    "Joohwan Seo and Arvind Kruthiventy and Soomi Lee and Megan Teng and Seoyeon Choi and Xiang Zhang and "
    "Jongeun Choi and Roberto Horowitz"
)
CITATION_BIBTEX = f"""@article{{seo2025equicontact,
  title  = {{{PAPER_TITLE}}},
  author = {{{PAPER_AUTHORS}}},
  year   = {{2025}}
}}"""

LAYOUTS = ("world", "ee")
_ROT6D = "rot6d = the first two columns of R, `(r11, r21, r31, r12, r22, r32)`"
_GAINS = "gains = 6 diagonal stiffnesses `(Kp_x, Kp_y, Kp_z, KR_x, KR_y, KR_z)` along the axes of the desired end-effector frame, N/m and N·m/rad"


def dataset_layout(info: dict) -> str:
    """``"world"`` or ``"ee"`` from a ``meta/info.json`` dict; raises ``ValueError`` otherwise."""
    feats = info["features"]

    def dim(key):
        return tuple(feats[key]["shape"])[0] if key in feats else None

    state, action = dim(schema.STATE), dim(schema.ACTION)
    if action == schema.EE_ACTION_DIM and schema.EE_POSE_IN_REF in feats:
        return "ee"
    if schema.WRENCH in feats or schema.REFERENCE_POSE in feats:
        raise ValueError(
            "this dataset has the older split world layout (observation.state 9, observation.wrench, "
            "observation.reference_pose); `lerobot-equicontact convert` still reads it, but push the converted "
            f"(end-effector) dataset or a dataset in the current layout: {schema.HOW_TO_RECORD}."
        )
    if state is not None and action is not None:
        try:
            schema.state_part_indices(feats[schema.STATE].get("names"))
            schema.action_part_indices(feats[schema.ACTION].get("names"), action)
            return "world"
        except schema.SchemaError as e:
            why = f" ({e})"
    else:
        why = ""
    raise ValueError(
        f"not an EquiContact dataset: observation.state dim {state}, action dim {action}, features "
        f"{sorted(feats)}; expected the world ({schema.WORLD_STATE_DIM} named floats / {schema.WORLD_ACTION_DIM}) or "
        f"end-effector (12/12) layout of lerobot_equicontact/datasets/schema.py{why}."
    )


def _feature_table(layout: str, cameras: list[str], action_names: list[str] | None = None) -> str:
    extra = [n for n in (action_names or []) if n not in schema.ACTION_NAMES]
    more = f"; then `{'`, `'.join(extra)}` (unchanged)" if extra else ""
    rows = {
        "world": [
            ("observation.state", schema.WORLD_STATE_DIM,
             "named floats (names in meta/info.json): `x..r32` measured end-effector (TCP) pose in the **world** frame "
             f"`[p (m), rot6d]`; {_ROT6D}; `fx..mz` force/torque `[f (N); m (N·m)]` at the TCP, expressed in the "
             "**end-effector** frame, gravity-compensated; `ref_x..ref_r32` reference (hole) frame in the world, `[p, rot6d]`. "
             "LeRobot's native recorder layout (`lerobot-record` writes the same)"),
            ("action", schema.WORLD_ACTION_DIM + len(extra),
             f"commanded **desired** pose in the world `[p, rot6d]` + 6 **linear** gains; {_GAINS}{more}"),
        ],
        "ee": [
            ("observation.state", 12, "`[GCEV(g, g_ref) (6), wrench (6)]`: geometric configuration error of the end-effector pose g w.r.t. the reference frame g_ref (left-invariant, no world pose), and the wrench in the **end-effector** frame"),
            ("observation.ee_pose_in_ref", 9, "`g_ref^-1 g` as `[p, rot6d]` (lets training re-draw reference noise per sample)"),
            ("action", 12 + len(extra), f"`g^-1 g_d` (desired pose in the current **end-effector** frame) as `[p (m), rotvec (rad)]` + **log10** gains; {_GAINS} (decode with `10**x`){more}"),
        ],
    }[layout]
    lines = ["| feature | dim | meaning |", "|---|---|---|"]
    lines += [f"| `{k}` | {d} | {m} |" for k, d, m in rows]
    lines += [f"| `{schema.IMAGE_PREFIX}{c}` | HxWx3 video | camera `{c}` |" for c in cameras]
    return "\n".join(lines)


def dataset_card_text(info: dict, reference_source: str | None = None, reference_noise: str | None = None,
                      extra: str | None = None) -> str:
    """Markdown description of a dataset: layout, frames, units, gain encoding, reference source/noise."""
    layout = dataset_layout(info)
    cameras = [k[len(schema.IMAGE_PREFIX):] for k in info["features"] if k.startswith(schema.IMAGE_PREFIX)]
    title = {"world": "world frame", "ee": "end-effector frame (left-invariant)"}[layout]
    action_names = list(info["features"].get(schema.ACTION, {}).get("names") or [])
    if layout == "ee":
        action_names = [n for n in action_names if n not in schema.EE_ACTION_NAMES]
    source = reference_source or "not stated by the writer"
    noise = reference_noise or ("none recorded; add it at training time" if layout == "ee" else "not stated by the writer")
    parts = [
        f"Peg-in-hole demonstrations for **EquiContact** ({title}), {info.get('total_episodes', '?')} episodes, "
        f"{info.get('total_frames', '?')} frames at {info.get('fps', schema.FPS)} Hz, robot type "
        f"`{info.get('robot_type')}`. Written by the `lerobot_equicontact` LeRobot plugin; reading it needs only "
        "LeRobot: `LeRobotDataset(repo_id)`.",
        "### Features and conventions\n\n" + _feature_table(layout, cameras, action_names),
        "\n".join([
            "- Poses are homogeneous transforms `g = [[R, p], [0, 1]]` mapping the end-effector frame into its parent; "
            "twists and wrenches are ordered linear first.",
            f"- Gains are {'log10 of the' if layout == 'ee' else 'linear (not log10)'} stiffnesses. The paper's gain modes "
            "(linear): low 300 everywhere, high 1000, contact `(1500, 1500, 300, 1500, 1500, 1500)`, insertion `(300, 300, 1500, 300, 300, 300)`.",
            f"- Reference frame source: {source}. Reference noise: {noise}.",
            "- Actions are executed by a geometric admittance controller (GAC) at 200 Hz; the policy runs at 30 Hz.",
        ]),
    ]
    if layout == "world":
        parts.append("Convert to the end-effector frame used for training with `lerobot-equicontact convert`.")
    if extra:
        parts.append(extra)
    return "\n\n".join(parts)


def card_kwargs(info: dict, reference_source: str | None = None, reference_noise: str | None = None,
                extra: str | None = None) -> dict:
    """Keyword arguments for LeRobot's ``create_lerobot_dataset_card`` / ``push_to_hub(**card_kwargs)``."""
    return {
        "dataset_description": dataset_card_text(info, reference_source, reference_noise, extra),
        "paper": PAPER_TITLE,
        "citation_bibtex": CITATION_BIBTEX,
    }


def hub_tags(info: dict, tags: list[str] | None = None) -> list[str]:
    return ["equicontact", "peg-in-hole", f"frame:{dataset_layout(info)}"] + list(tags or [])


def write_dataset_card(root: str | Path, reference_source: str | None = None, reference_noise: str | None = None,
                       tags: list[str] | None = None, license: str = "apache-2.0") -> Path:
    """Write ``README.md`` (LeRobot's card template + our description) into a local dataset root."""
    from lerobot.datasets.utils import create_lerobot_dataset_card

    root = Path(root)
    info = json.loads((root / "meta" / "info.json").read_text())
    card = create_lerobot_dataset_card(tags=hub_tags(info, tags), license=license,
                                       **card_kwargs(info, reference_source, reference_noise))
    path = root / "README.md"
    card.save(path)
    return path


def push_dataset(root: str | Path, repo_id: str, private: bool = False, tags: list[str] | None = None,
                 reference_source: str | None = None, reference_noise: str | None = None,
                 branch: str | None = None, license: str = "apache-2.0", upload_large_folder: bool = False) -> str:
    """Push a local dataset with LeRobot's ``push_to_hub`` (repo, files, card, ``v3.0`` tag).

    Returns the dataset's Hub URL. Raises ``ValueError`` for a non-EquiContact dataset, before
    any network call.
    """
    from huggingface_hub import constants
    from lerobot.datasets import LeRobotDataset

    root = Path(root)
    info = json.loads((root / "meta" / "info.json").read_text())
    kwargs = card_kwargs(info, reference_source, reference_noise)  # validates the layout first
    dataset = LeRobotDataset(repo_id, root=root)
    dataset.push_to_hub(branch=branch, tags=hub_tags(info, tags), license=license, private=private,
                        upload_large_folder=upload_large_folder, **kwargs)
    return f"{constants.ENDPOINT}/datasets/{repo_id}"


def pull_dataset(repo_id: str, root: str | Path | None = None, revision: str | None = None,
                 download_videos: bool = True):
    """``LeRobotDataset(repo_id, root, revision)``: downloads (needs the ``v3.0`` tag) into ``root``
    or the LeRobot Hub cache, and returns the dataset."""
    from lerobot.datasets import LeRobotDataset

    return LeRobotDataset(repo_id, root=None if root is None else Path(root), revision=revision,
                          download_videos=download_videos)


def add_hub_arguments(parser: argparse.ArgumentParser) -> None:
    """``--push-to-hub``, ``--private``, ``--hub-tags`` (for CLIs that write a dataset)."""
    g = parser.add_argument_group("Hugging Face Hub")
    g.add_argument("--push-to-hub", action="store_true", help="upload the dataset (LeRobot push_to_hub, v3.0 tag)")
    g.add_argument("--private", action="store_true", help="with --push-to-hub: create a private repo")
    g.add_argument("--hub-tags", nargs="*", default=None, help="extra tags for the dataset card")


def push_from_args(args: argparse.Namespace, root: str | Path, repo_id: str, **kwargs) -> str | None:
    """Push if ``args.push_to_hub``; returns the URL or None."""
    if not getattr(args, "push_to_hub", False):
        return None
    return push_dataset(root, repo_id, private=getattr(args, "private", False),
                        tags=getattr(args, "hub_tags", None), **kwargs)
