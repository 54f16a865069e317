"""How much of the wiping task's marker line can the wrist cameras see at the start of an episode?

For each seed, the scene is reset (wrist light and platform surface: the benchmark's wiping scene)
and rendered once with the ink hidden, then once per segment with only that segment inked. A
segment is *visible* when at least one pixel of either camera changes; the script prints, per
image size, the fraction of the line's segments visible and the mean number of pixels a visible
segment changes (both cameras together). The yellow eraser and the fingers sit in the middle of both
wrist images, so the line under and next to the tool is hidden.

    MUJOCO_GL=egl python perf/wipe_line_visibility.py --seeds $(seq 1000 1019) --image-sizes 64 128 \\
        --save /tmp/wipe_views.png
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from lerobot_equicontact.envs import EquiContactEnv  # noqa: E402


def camera_pixels(env) -> np.ndarray:
    """``(n_cameras, H, W, 3)`` of the current state, as the observation renders them."""
    return np.stack([env._cameras.rgb(env.data, c, env.image_size).astype(np.int16) for c in env.cameras])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(1000, 1020)))
    ap.add_argument("--image-sizes", type=int, nargs="+", default=[64, 128])
    ap.add_argument("--preset", default="flat_ood")
    ap.add_argument("--save", default=None, help="a PNG of the first seed's views (both cameras), per image size")
    args = ap.parse_args()
    print(f"wipe, {args.preset}, wrist light + platform surface, seeds {args.seeds[0]}-{args.seeds[-1]} "
          f"({len(args.seeds)})")
    print("| image size | segments visible at reset | pixels changed per visible segment (mean) |\n|---|---:|---:|")
    views = []
    for size in args.image_sizes:
        env = EquiContactEnv(task="wipe", image_size=size, lighting="wrist", platform_surface=True)
        task = env.task_impl
        visible, pixels = [], []
        for i, seed in enumerate(args.seeds):
            obs, _ = env.reset(seed=seed, options={"preset": args.preset})
            if i == 0:
                views.append(np.concatenate(list(obs["pixels"].values()), axis=1))
            rgba = env.model.geom_rgba
            ink = rgba[task.segment_geoms].copy()
            rgba[task.segment_geoms, 3] = 0.0
            blank = camera_pixels(env)
            for k, g in enumerate(task.segment_geoms):
                rgba[g] = ink[k]
                changed = int(np.any(camera_pixels(env) != blank, axis=-1).sum())
                rgba[g, 3] = 0.0
                visible.append(changed > 0)
                if changed:
                    pixels.append(changed)
            rgba[task.segment_geoms] = ink
        env.close()
        print(f"| {size}x{size} | {np.mean(visible):.0%} | {np.mean(pixels):.1f} |")
    if args.save:
        from PIL import Image

        h = max(v.shape[0] for v in views)
        rows = [np.asarray(Image.fromarray(v).resize((v.shape[1] * h // v.shape[0], h), Image.NEAREST)) for v in views]
        Image.fromarray(np.concatenate(rows, axis=0)).resize((rows[0].shape[1] * 4, h * 4 * len(rows)),
                                                             Image.NEAREST).save(args.save)


if __name__ == "__main__":
    main()
