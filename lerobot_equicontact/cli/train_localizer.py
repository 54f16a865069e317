"""``lerobot-equicontact train-localizer``: train the wrist localizer from rendered wrist-camera frames.

Renders ``--frames`` labelled frames of both wrist cameras around the hole of randomized flat and
tilted platforms and
uniformly rotated ones (no expert; ``lerobot_equicontact/envs/wrist_frames.py``), fits the small CNN of
``lerobot_equicontact/policies/gcompact/localizer.py`` to regress the reference frame in the
end-effector frame, prints its held-out RMSE and saves ``config.json`` + ``model.safetensors`` in
``--output-dir``. Give that folder to G-CompACT with ``--policy.wrist_localizer=DIR`` (training) or
``lerobot-equicontact attach-localizer`` (an existing checkpoint).
"""

from __future__ import annotations

import argparse

from ._args import positive_float, positive_int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train-localizer",
        help="train the wrist-camera localizer of the reference frame from rendered frames",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--output-dir", required=True, help="localizer folder (config.json, model.safetensors)")
    p.add_argument("--frames", type=positive_int, default=6000, help="rendered frames (default 6000, about 3 min)")
    p.add_argument("--image-size", type=positive_int, default=64, help="wrist image side in pixels, as the policy's (default 64)")
    p.add_argument("--scene-kinds", nargs="+", choices=("flat", "tilted", "any"), default=["flat", "tilted", "any"],
                   help="platform scenes, cycled (lerobot_equicontact/reference/scenes.py): 'flat', 'tilted' (the paper's "
                        "Diff-EDF data) and 'any' (uniformly random rotations); default all three: with flat and tilted only "
                        "the x90/x135 errors were 3x larger (docs/results.md)")
    p.add_argument("--steps", type=positive_int, default=2000, help="optimisation steps (default 2000)")
    p.add_argument("--batch-size", type=positive_int, default=64)
    p.add_argument("--lr", type=positive_float, default=1e-3, help="peak learning rate (one-cycle schedule)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=positive_int, default=None,
                   help="torch CPU threads (default: the cores idle when it starts, or OMP_NUM_THREADS)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    import torch

    from lerobot_equicontact.envs.wrist_frames import render_wrist_frames
    from lerobot_equicontact.policies.gcompact.localizer import LocalizerConfig, save_localizer, train_localizer
    from lerobot_equicontact.threads import stage_threads

    torch.set_num_threads(args.threads or stage_threads())
    print(f"train-localizer: {torch.get_num_threads()} torch thread(s)", flush=True)
    t0 = time.perf_counter()
    frames = render_wrist_frames(args.frames, image_size=args.image_size, seed=args.seed, progress=True,
                                 kinds=tuple(args.scene_kinds))
    print(f"train-localizer: {args.frames} frames rendered in {time.perf_counter() - t0:.0f} s", flush=True)
    config = LocalizerConfig(cameras=frames.cameras, image_size=args.image_size)
    model = train_localizer(frames.images, frames.labels, config, steps=args.steps, batch_size=args.batch_size,
                            lr=args.lr, seed=args.seed, log=lambda s: print(s, flush=True))
    model.config.metrics["scene_kinds"] = list(args.scene_kinds)
    model.config.metrics["render_seconds"] = round(time.perf_counter() - t0 - model.config.metrics["train_seconds"], 1)
    out = save_localizer(model, args.output_dir)
    print(f"train-localizer: saved {out}", flush=True)
    return 0
