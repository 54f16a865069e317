"""``lerobot-equicontact pick-place``: the full pick-and-place pipeline (paper Algorithm 1).

Chains a picking and a placing policy in one ``--env.task=pick_place`` episode per seed: the peg
starts free on a fixed pick board, the picking policy (trained on ``collect --task pick``, e.g.
G-CompACT with ``--policy.task=pick``) grasps and lifts it against the peg's grasp frame; once
it is held 5 cm up for 0.2 s the env re-estimates the reference frame — the place frame on the
platform of ``--presets`` — and the placing policy (trained on insertion demos) inserts it with
GAC. Both policies are end-effector-frame checkpoints (``pretrained_model`` folders). Per preset it
writes ``per_episode.csv`` (stage reached, failure reason, grasp offset), ``results.md``,
``eval_info.json`` and videos under ``--output-dir/<preset>``, and prints the table with the
failure cases (``pick_timeout``, ``pick_peg_fallen``, ``place_peg_dropped``, ``place_jam``,
``place_timeout``). Code: ``lerobot_equicontact/benchmark/pick_place.py``; the env's stages:
``lerobot_equicontact/envs/tasks/pick_place.py``.
"""

from __future__ import annotations

import argparse

from ._args import nonnegative_float, nonnegative_int, positive_int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("pick-place", help="evaluate the chained pick-and-place pipeline (two policies, one episode)",
                       description=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--pick-policy", required=True, help="picking policy: a pretrained_model folder (task pick, EE frame)")
    p.add_argument("--place-policy", required=True, help="placing policy: a pretrained_model folder (insertion, EE frame)")
    p.add_argument("--output-dir", required=True, help="per-preset results and videos go to OUTPUT_DIR/<preset>")
    p.add_argument("--presets", nargs="+", default=["flat_in_dist", "tilted_30"],
                   help="platform presets of the place (default: flat_in_dist tilted_30, the paper's full-pipeline table)")
    p.add_argument("--episodes", type=positive_int, default=20, help="episodes per preset (default 20)")
    p.add_argument("--seed", type=int, default=1000, help="first episode seed (episode i: seed + i)")
    p.add_argument("--embodiment", choices=("floating", "arm"), default="floating")
    p.add_argument("--image-size", type=positive_int, default=64, help="wrist image side, as the policies were trained")
    p.add_argument("--reference", default="ground_truth",
                   help="provider of the frames: ground_truth, noisy, or a point-cloud provider of the platform "
                        "(registration, diffedf:<checkpoint>) with --peg-reference for the peg")
    p.add_argument("--peg-reference", default=None,
                   help="with a point-cloud --reference: the peg's Diff-EDF, diffedf:<checkpoint> "
                        "(`lerobot-equicontact train-edf --object peg`); it estimates the pick frame and the held peg")
    p.add_argument("--reference-position-noise", type=nonnegative_float, default=0.02, help="noisy: +- m per axis")
    p.add_argument("--reference-rotation-noise-deg", type=nonnegative_float, default=8.0, help="noisy: +- deg per axis")
    p.add_argument("--episode-length", type=positive_int, default=None, help="env steps per episode (default 750 = 25 s: pick, transit, place)")
    p.add_argument("--videos", type=nonnegative_int, default=2, help="episodes rendered to videos per preset (default 2)")
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=positive_int, default=None,
                   help="torch CPU threads (default: the cores idle when it starts, or OMP_NUM_THREADS)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import torch

    from lerobot_equicontact.benchmark.pick_place import report_markdown, run_pick_place
    from lerobot_equicontact.envs import validation as v
    from lerobot_equicontact.envs.presets import PRESETS
    from lerobot_equicontact.threads import stage_threads

    for preset in args.presets:
        v.check_choice(preset, "--presets", PRESETS)
    from lerobot_equicontact.envs.tasks import get_task_class

    kind, checkpoint = v.parse_reference(args.reference, "--reference")
    v.check_object_references(kind in v.POINT_CLOUD_REFERENCES, args.peg_reference, get_task_class("pick_place"),
                              "--reference", "--peg-reference")
    for flag, ckpt in (("--reference", checkpoint),
                       ("--peg-reference", args.peg_reference and v.check_peg_reference(args.peg_reference, "--peg-reference"))):
        if ckpt:
            v.checkpoint_source(ckpt, flag)
    torch.set_num_threads(args.threads or stage_threads())
    table = []
    for preset in args.presets:
        s = run_pick_place(args.pick_policy, args.place_policy, f"{args.output_dir}/{preset}", preset=preset,
                           episodes=args.episodes, first_seed=args.seed, embodiment=args.embodiment,
                           image_size=args.image_size, reference=args.reference, peg_reference=args.peg_reference,
                           reference_noise=(args.reference_position_noise, args.reference_rotation_noise_deg),
                           episode_length=args.episode_length, videos=args.videos, device=args.device)
        peg = f", peg {args.peg_reference}" if args.peg_reference else ""
        table.append(report_markdown(s, f"{args.embodiment}, {preset}, reference {args.reference}{peg}"))
    print(table[0] + "".join(t.split("\n", 2)[2] for t in table[1:]), end="")
    return 0
