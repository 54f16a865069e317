"""``lerobot-equicontact finish-recording``: a ``lerobot-record`` session on ``equicontact_sim`` ->
a world-frame dataset with the project's schema and per-episode prompts (optionally pushed)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "finish-recording",
        help="split a lerobot-record dataset of equicontact_sim into the world-frame schema; per-episode prompts",
        description=(
            "lerobot-record stores every scalar of the robot in one observation.state (24 = pose 9, wrench 6, "
            "reference pose 9). Write a NEW dataset with observation.state (9), observation.wrench (6) and "
            "observation.reference_pose (9) (data, stats and per-episode stats sliced, videos copied), give each "
            "episode a task string from the paper's prompt list, and optionally push it to the Hub."
        ),
    )
    p.add_argument("--root", required=True, help="the lerobot-record dataset root (--dataset.root)")
    p.add_argument("--output-root", required=True, help="directory to create (must not exist)")
    p.add_argument("--output-repo-id", default="local/pih_world_teleop", help="repo id (for --push-to-hub)")
    p.add_argument("--prompts", default="pih_place", help="prompt set of lerobot_equicontact.prompts, or 'none'")
    p.add_argument("--seed", type=int, default=0, help="seed of the per-episode prompt shuffle")
    p.add_argument("--reference-source", default="ground truth (simulator)", help="stated on the dataset card")
    from ..datasets.hub import add_hub_arguments

    add_hub_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..datasets.hub import push_from_args
    from ..robots.record_layout import finish_recording

    prompts = None if args.prompts.lower() == "none" else args.prompts
    out = finish_recording(args.root, args.output_root, prompt_set=prompts, seed=args.seed)
    print(f"wrote {out}")
    url = push_from_args(args, out, args.output_repo_id, reference_source=args.reference_source,
                         reference_noise="none (ground-truth reference; add noise at training time)")
    if url:
        print(f"pushed {url}")
    return 0
