"""``lerobot-equicontact collect``: scripted-expert demonstrations -> world-frame LeRobotDataset."""

from __future__ import annotations

import argparse
import math
import os
import sys


def register(sub: argparse._SubParsersAction) -> None:
    from ..envs.tasks import task_names
    from ..envs.scene import LIGHTINGS
    from ..envs.validation import EMBODIMENTS

    p = sub.add_parser(
        "collect",
        help="record scripted-expert peg-in-hole demonstrations as a world-frame LeRobotDataset",
        description=(
            "Run the MuJoCo peg-in-hole env with the privileged scripted expert (high gains to align, contact "
            "gains to touch and search, insertion gains once the tip entered) and write the successful episodes "
            "as a LeRobotDataset v3.0 (videos for the wrist cameras) with the world-frame schema of "
            "lerobot_equicontact/datasets/schema.py. Open it with LeRobotDataset(repo_id, root=ROOT); convert it "
            "to the end-effector frame with `lerobot-equicontact convert`."
        ),
    )
    p.add_argument("--output-repo-id", required=True, help="repo id of the new dataset, e.g. local/pih_world")
    p.add_argument("--root", required=True,
                   help="directory to create (must not exist). Stopped early (Ctrl+C, SIGTERM, --max-attempts used "
                        "up), collect keeps the finished episodes there as a dataset and exits non-zero")
    p.add_argument("--episodes", type=int, required=True, help="number of successful episodes to keep")
    p.add_argument("--preset", default="flat_in_dist", help="platform preset (flat_in_dist, flat_ood, tilted_30, ...)")
    p.add_argument("--embodiment", "--variant", dest="embodiment", default="arm", choices=EMBODIMENTS,
                   help="Panda arm or floating gripper (--variant: the old name)")
    p.add_argument("--task", default="insert", choices=task_names(),
                   help="insert: the peg held in the hand goes into the hole (action 15); pick: grasp the free peg "
                        "on the board and lift it (action 16, the last column is the gripper command gripper.cmd)")
    p.add_argument("--image-size", type=int, default=128, help="square wrist-camera resolution (16..640)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--reference", default="ground_truth", choices=["ground_truth", "noisy"],
                   help="reference-frame provider recorded in observation.state ref_x..ref_r32 (noise is better added at training time)")
    p.add_argument("--execution-noise", type=float, nargs=2, metavar=("POS_MM", "ROT_DEG"), default=None,
                   help="DART noise on the executed command (std per axis, mm and deg; the label stays the "
                        "expert's clean command); default 0.8 1.5, '0 0' to execute the expert exactly")
    p.add_argument("--lighting", default="world", choices=LIGHTINGS,
                   help="world: a world-fixed light (default); wrist: the light moves with the wrist cameras "
                        "(evaluate with the same --env.lighting)")
    p.add_argument("--randomize-background", action="store_true",
                   help="a random table colour per episode, so that the policy does not key on the background "
                        "around the board (evaluate without it; docs/env.md 'Background')")
    p.add_argument("--platform-surface", action="store_true",
                   help="a plate around the board that moves with the platform (evaluate with the same "
                        "--env.platform_surface=true; docs/env.md 'Background')")
    p.add_argument("--task-labels", action="store_true",
                   help="also record the task's privileged training labels as observation.<name> (wipe: "
                        "observation.marker_line, the line's vertices in the board frame; for --policy.aux_line_weight)")
    p.add_argument("--max-episode-steps", type=int, default=300)
    p.add_argument("--max-attempts", type=int, default=None, help="give up after this many attempts (default 2N+5)")
    p.add_argument("--push-to-hub", action="store_true")
    p.add_argument("--private", action="store_true")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..errors import UserError

    noise = args.execution_noise
    if noise is not None and not all(math.isfinite(v) and v >= 0 for v in noise):
        raise UserError(f"--execution-noise: expected two finite numbers >= 0 (POS_MM ROT_DEG), got {noise[0]:g} {noise[1]:g}.")
    from ..datasets.collect import CollectionStopped, collect_demonstrations

    try:
        result = _collect(args, collect_demonstrations)
    except CollectionStopped as e:  # SIGINT/SIGTERM: the finished episodes are kept (the message says where)
        print(f"error: {e}", file=sys.stderr)
        return e.exit_status
    except KeyboardInterrupt:  # Ctrl+C outside the collection loop (e.g. while starting up)
        where = "nothing was written" if not os.path.lexists(args.root) else f"the dataset at {args.root} is complete"
        print(f"error: collect interrupted by SIGINT; {where}.", file=sys.stderr)
        return 130
    print(
        f"kept {result.episodes} successful episodes ({result.frames} frames) out of {result.attempts} attempts; "
        f"{result.failed} failed {dict(result.failures) if result.failed else ''}-> {result.root}"
    )
    return 0


def _collect(args: argparse.Namespace, collect_demonstrations):
    return collect_demonstrations(
        repo_id=args.output_repo_id,
        root=args.root,
        episodes=args.episodes,
        preset=args.preset,
        embodiment=args.embodiment,
        task=args.task,
        image_size=args.image_size,
        seed=args.seed,
        reference=args.reference,
        max_episode_steps=args.max_episode_steps,
        max_attempts=args.max_attempts,
        lighting=args.lighting,
        randomize_background=args.randomize_background,
        platform_surface=args.platform_surface,
        task_labels=args.task_labels,
        **({} if args.execution_noise is None else
           {"execution_noise": (args.execution_noise[0] / 1000.0, args.execution_noise[1])}),
        push_to_hub=args.push_to_hub,
        private=args.private,
    )
