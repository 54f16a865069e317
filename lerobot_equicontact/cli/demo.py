"""``lerobot-equicontact demo``: the whole EquiContact pipeline on an embedded default.

1. collect scripted-expert demonstrations on the fixed flat platform (world frame);
2. convert them to the end-effector frame (GCEV + wrench in, relative pose + log10 gains out);
3. train a small G-CompACT with ``lerobot-train`` (reference-noise augmentation off by default on
   this CPU budget, ``--train-reference-noise`` turns it on);
4. evaluate it with ``lerobot-eval`` on the training platform and on platform poses never seen
   (exact reference frames by default, ``--reference noisy`` perturbs them);
5. print the success table and keep the evaluation videos.

Every stage is the same command a user would type (printed before it runs), so the demo doubles as
a worked example. Stages whose output already exists are skipped (``--force`` redoes them).
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from ..benchmark.stages import bin_path as _bin, read_success as _read_success, run as _run_stage
from ..datasets.completeness import has_episodes
from ..threads import stage_threads, thread_env
from ._args import nonnegative_float, positive_int

DEFAULT_SCENARIOS = ("flat_in_dist", "flat_ood", "tilted_30", "x90")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="run the whole pipeline (collect -> convert -> train -> evaluate) on a small default",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--output-dir", type=Path, default=Path("outputs/demo"), help="where data, checkpoints, videos go")
    p.add_argument("--episodes", type=positive_int, default=30, help="expert demonstrations to collect")
    p.add_argument("--train-steps", type=positive_int, default=1500, help="G-CompACT optimisation steps")
    p.add_argument("--batch-size", type=positive_int, default=8)
    p.add_argument("--eval-episodes", type=positive_int, default=4, help="evaluation episodes per scenario")
    p.add_argument("--scenarios", nargs="+", default=list(DEFAULT_SCENARIOS),
                   help="env presets to evaluate on (flat_in_dist is the training platform)")
    p.add_argument("--embodiment", "--variant", dest="embodiment", choices=["floating", "arm"], default="floating",
                   help="floating gripper (fast, default) or the 7-DoF torque-controlled arm (--variant: the old name)")
    p.add_argument("--image-size", type=positive_int, default=64, help="wrist-camera resolution (square)")
    p.add_argument("--reference", choices=["ground_truth", "noisy"], default="ground_truth",
                   help="reference frame at evaluation: exact (default), or perturbed by the env's noisy "
                        "provider (uniform, --eval-reference-noise)")
    p.add_argument("--eval-reference-noise", type=nonnegative_float, nargs=2, default=(0.005, 2.0), metavar=("M", "DEG"),
                   help="with --reference=noisy: uniform per-axis noise of the reference frame (metres, degrees)")
    p.add_argument("--train-reference-noise", type=nonnegative_float, nargs=2, default=(0.0, 0.0), metavar=("M", "DEG"),
                   help="reference-noise augmentation at training (the paper: 0.02 m, 8 deg; 0 0 = off, the "
                        "default here). The noise makes the policy rely on vision for the last millimetres, which "
                        "this CPU budget does not train: measured 0/20 with the paper's noise, see docs/results.md")
    p.add_argument("--device", default="cpu", help="torch device for training and evaluation")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--force", action="store_true", help="redo stages whose outputs exist")
    p.set_defaults(func=run)


def _run(cmd: list[str]) -> float:
    """A stage as a subprocess with the intra-op threads chosen when it starts (``threads.py``)."""
    return _run_stage(cmd, extra_env=thread_env(stage_threads()))


def run(args: argparse.Namespace) -> int:
    out = args.output_dir.resolve()
    world, ee = out / "data" / "pih_world", out / "data" / "pih_ee"
    train_dir = out / "train"
    t0 = time.perf_counter()

    if args.force:
        for d in (world, ee, train_dir, out / "eval"):
            shutil.rmtree(d, ignore_errors=True)
    if not has_episodes(world, args.episodes):  # absent, or kept short by a stopped collect
        shutil.rmtree(world, ignore_errors=True)
        shutil.rmtree(ee, ignore_errors=True)
        _run([_bin("lerobot-equicontact"), "collect", "--output-repo-id", "local/pih_world", "--root", str(world),
              "--episodes", str(args.episodes), "--preset", "flat_in_dist", "--embodiment", args.embodiment,
              "--image-size", str(args.image_size), "--seed", str(args.seed)])
    if not (ee / "meta" / "info.json").exists():
        shutil.rmtree(ee, ignore_errors=True)
        _run([_bin("lerobot-equicontact"), "convert", "--repo-id", "local/pih_world", "--root", str(world),
              "--output-repo-id", "local/pih_ee", "--output-root", str(ee)])
    ckpt = train_dir / "checkpoints" / "last" / "pretrained_model"
    if not ckpt.exists():
        shutil.rmtree(train_dir, ignore_errors=True)
        _run([_bin("lerobot-train"), "--policy.type=gcompact", "--dataset.repo_id=local/pih_ee",
              f"--dataset.root={ee}", f"--policy.device={args.device}", "--policy.push_to_hub=false",
              "--policy.pretrained_backbone_weights=null", "--policy.text_encoder=null",
              "--policy.dim_model=128", "--policy.dim_feedforward=512", "--policy.n_encoder_layers=2",
              "--policy.n_decoder_layers=1", "--policy.n_vae_encoder_layers=2",
              "--policy.chunk_size=30", "--policy.n_action_steps=1", "--policy.optimizer_lr=3e-4",
              "--policy.optimizer_lr_backbone=3e-5",
              *(["--policy.reference_noise=false"] if not any(args.train_reference_noise) else
                [f"--policy.reference_noise_position={args.train_reference_noise[0]}",
                 f"--policy.reference_noise_rotation_deg={args.train_reference_noise[1]}"]),
              f"--steps={args.train_steps}", f"--batch_size={args.batch_size}", "--num_workers=0",
              f"--save_freq={args.train_steps}", f"--log_freq={max(1, args.train_steps // 10)}",
              f"--seed={args.seed}", f"--output_dir={train_dir}", "--wandb.enable=false"])

    results: dict[str, tuple[int, int]] = {}
    for scenario in args.scenarios:
        eval_dir = out / "eval" / scenario
        if not (eval_dir / "eval_info.json").exists():
            shutil.rmtree(eval_dir, ignore_errors=True)
            _run([_bin("lerobot-eval"), f"--policy.path={ckpt}", f"--policy.device={args.device}",
                  "--env.type=equicontact_pih", f"--env.preset={scenario}", "--env.policy_frame=ee",
                  f"--env.embodiment={args.embodiment}", f"--env.image_size={args.image_size}",
                  f"--env.reference={args.reference}", "--env.clip_actions=true",
                  f"--env.reference_position_noise={args.eval_reference_noise[0]}",
                  f"--env.reference_rotation_noise_deg={args.eval_reference_noise[1]}",
                  f"--eval.n_episodes={args.eval_episodes}",
                  f"--eval.batch_size={min(2, args.eval_episodes)}", f"--seed={args.seed + 1000}",
                  f"--output_dir={eval_dir}"])
        results[scenario] = _read_success(eval_dir)

    print("\nEquiContact demo: G-CompACT trained on the flat platform only "
          f"({args.episodes} demos, {args.train_steps} steps, {args.embodiment} embodiment, reference={args.reference})\n")
    print(f"| {'scenario':14s} | {'seen in training':16s} | success |")
    print(f"|{'-' * 16}|{'-' * 18}|---------|")
    for scenario, (ok, n) in results.items():
        seen = "yes" if scenario == "flat_in_dist" else "no"
        print(f"| {scenario:14s} | {seen:16s} | {ok:>3d} / {n:<3d}|")
    print(f"\nVideos: {out / 'eval'}/<scenario>/videos   Checkpoint: {ckpt}")
    print(f"Total time: {(time.perf_counter() - t0) / 60:.1f} min")
    return 0
