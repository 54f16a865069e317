"""``lerobot-equicontact train-edf``: train the small Diff-EDF reference model from simulator scenes.

Renders ``--num-scenes`` segmented platform clouds from the env's two external depth cameras
(half flat, half tilted, randomized in position and yaw, as the paper's 10 + 10; with ``--object
peg`` the pick_place scene's free peg, half standing on the pick board, half held), trains the
model (denoising score matching on SE(3) + energy NCE), saves a Hub-compatible checkpoint with
``save_pretrained`` in ``--output-dir`` and prints its RMSE on the training scenes in the paper's
table format. Load it with ``DiffEDFReference.from_pretrained(DIR)``.
"""

from __future__ import annotations

import argparse

from ._args import nonnegative_int, positive_float, positive_int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train-edf",
        help="train the Diff-EDF reference-frame model from simulated depth clouds",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--output-dir", required=True, help="checkpoint folder (config.json, model.safetensors, training_log.json)")
    p.add_argument("--num-scenes", type=positive_int, default=100,
                   help="training scenes, half flat and half tilted (default 100; with 20 the estimator overfits them, "
                        "docs/results.md)")
    p.add_argument("--num-any-scenes", type=nonnegative_int, default=0,
                   help="extra scenes with uniformly random board rotations (held up, seen from any side); "
                        "not in the paper; in docs/benchmarks.md it fixed the x135 preset, not y45/x90 (default 0)")
    p.add_argument("--steps", type=positive_int, default=3000, help="optimisation steps (default 3000, about 5 min on 2 CPU threads)")
    p.add_argument("--lr", type=positive_float, default=3e-3, help="peak learning rate (one-cycle schedule)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--object", choices=("platform", "peg"), default="platform",
                   help="what the model estimates: the platform's hole frame (default; flat/tilted scenes) or the free "
                        "peg's grasp frame (pick_place scenes, half standing on the pick board, half held after the grasp; "
                        "for --env.peg_reference)")
    p.add_argument("--source", choices=("sim", "synthetic"), default="sim",
                   help="'sim': MuJoCo env depth cameras (default); 'synthetic': analytic template clouds, no MuJoCo")
    p.add_argument("--init", default=None, help="start from this checkpoint folder or Hub repo id instead of a fresh model")
    p.add_argument("--threads", type=positive_int, default=None,
                   help="torch CPU threads (default: the cores idle when it starts, or OMP_NUM_THREADS; "
                        "lerobot_equicontact/threads.py)")
    p.add_argument("--no-eval", action="store_true", help="skip the RMSE evaluation on the training scenes")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from lerobot_equicontact.errors import UserError

    if args.object == "peg" and (args.source != "sim" or args.num_any_scenes):
        raise UserError("--object peg: peg scenes come from the simulator only; drop --source synthetic and --num-any-scenes.")
    if args.init:  # a missing folder is one line, before torch loads
        from lerobot_equicontact.envs.validation import checkpoint_source

        checkpoint_source(args.init, "--init")
    import json
    import time
    from pathlib import Path

    import numpy as np
    import torch

    from lerobot_equicontact.reference.diffedf import DiffEDFModel, DiffEDFReference
    from lerobot_equicontact.reference.diffedf.training import train_diffedf
    from lerobot_equicontact.reference.evaluation import COLUMNS, evaluate_provider, format_rmse_row
    from lerobot_equicontact.reference.diffedf.config import object_config
    from lerobot_equicontact.reference.scenes import simulated_peg_scenes, simulated_scenes, synthetic_scenes

    from lerobot_equicontact.threads import stage_threads

    torch.set_num_threads(args.threads or stage_threads())
    print(f"train-edf: {torch.get_num_threads()} torch thread(s)", flush=True)
    torch.manual_seed(args.seed)
    out = Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    if args.object == "peg":
        scenes = simulated_peg_scenes(args.num_scenes, seed=args.seed, progress=True)
    elif args.source == "sim":
        scenes = simulated_scenes(args.num_scenes, seed=args.seed, progress=True, num_any=args.num_any_scenes)
    else:
        scenes = synthetic_scenes(args.num_scenes, seed=args.seed, num_any=args.num_any_scenes)
    t_data = time.perf_counter() - t0

    model = DiffEDFModel.from_pretrained(args.init) if args.init else DiffEDFModel(object_config(args.object, seed=args.seed))
    t0 = time.perf_counter()
    history = train_diffedf(model, scenes, steps=args.steps, lr=args.lr, seed=args.seed, progress=True)
    t_train = time.perf_counter() - t0
    model.config.extra = {"object": args.object, "source": args.source, "num_scenes": args.num_scenes,
                          "num_any_scenes": args.num_any_scenes, "steps": args.steps,
                          "lr": args.lr, "seed": args.seed, "train_seconds": round(t_train, 1)}
    model.save_pretrained(out)

    log = {"data_seconds": t_data, "train_seconds": t_train, "history": history,
           "scene_poses": [np.asarray(s.pose).tolist() for s in scenes]}
    print(f"rendered {len(scenes)} scenes in {t_data:.1f} s; trained {args.steps} steps in {t_train:.1f} s "
          f"({t_train / args.steps:.2f} s/step); saved to {out}")
    if not args.no_eval:
        res = evaluate_provider(DiffEDFReference(model), scenes)
        log["train_rmse"] = dict(zip(COLUMNS, res["rmse"].tolist()))
        print("RMSE on the training scenes (mm, deg):")
        print("| model | " + " | ".join(COLUMNS) + " |")
        print("|---" * 7 + "|")
        print(format_rmse_row(f"Diff-EDF ({args.object})", res["rmse"]))
        print(f"inference {np.mean(res['seconds']):.2f} s/estimate")
    (out / "training_log.json").write_text(json.dumps(log, indent=1))
    return 0
