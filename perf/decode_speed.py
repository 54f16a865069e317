"""Video decoding on the training data loader: torchcodec (FFmpeg's shared libraries) vs pyav.

    HF_HUB_OFFLINE=1 python perf/decode_speed.py [--episodes 4] [--frames 150] [--image-size 64] [--samples 300]

Writes a synthetic world-frame dataset (two wrist cameras, AV1 videos as LeRobot encodes them)
into a temporary directory, then in the same run and for each backend opens it with
``LeRobotDataset(..., video_backend=B)`` and reads ``--samples`` frames at shuffled indices, as
``lerobot-train``'s sampler does (one process, ``torch`` on 1 thread). Prints samples/s per backend,
the ratio, and the largest pixel difference between the two decoders' frames.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--image-size", type=int, default=64)
    ap.add_argument("--samples", type=int, default=300)
    args = ap.parse_args()

    import numpy as np
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_equicontact.datasets import schema
    from lerobot_equicontact.datasets.synthetic import write_synthetic_world_dataset

    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "world"
        write_synthetic_world_dataset("bench/world", root, args.episodes, args.frames, args.image_size, seed=0)
        order = rng.permutation(args.episodes * args.frames)[: args.samples]
        keys = [schema.image_key(cam) for cam in schema.WRIST_CAMERAS]
        rates, frames = {}, {}
        for backend in ("torchcodec", "pyav"):
            ds = LeRobotDataset("bench/world", root=root, video_backend=backend)
            ds[int(order[0])]  # open the decoders once
            t = time.perf_counter()
            got = [torch.stack([ds[int(i)][k] for k in keys]) for i in order]
            rates[backend] = len(order) / (time.perf_counter() - t)
            frames[backend] = torch.stack(got)
        diff = (frames["torchcodec"] - frames["pyav"]).abs().max().item() * 255

    print(f"{len(order)} shuffled samples of {args.episodes} x {args.frames} frames, 2 cameras "
          f"{args.image_size}x{args.image_size}, {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs\n")
    print("| decoder | samples/s | vs pyav |")
    print("|---|---:|---:|")
    for backend, rate in rates.items():
        print(f"| {backend} | {rate:,.1f} | {rate / rates['pyav']:.2f}x |")
    print(f"\nlargest pixel difference between the decoders: {diff:.1f} / 255")


if __name__ == "__main__":
    main()
