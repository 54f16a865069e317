"""Converter throughput against plain iteration of the same dataset with ``LeRobotDataset``.

    HF_HUB_OFFLINE=1 python perf/convert_speed.py [--episodes 6] [--frames 150] [--image-size 64]

Writes a synthetic world-frame dataset (two wrist cameras, videos) into a temporary directory,
then times in the same run:

* ``read (LeRobotDataset)``: ``ds[i]`` for every frame — what any consumer of the dataset pays
  (parquet rows + video decoding);
* ``read, no video``: the same iteration over the numeric columns only (``ds.hf_dataset``), the
  cheapest possible pass over the frames;
* ``convert``: ``lerobot_equicontact.datasets.convert.convert_dataset`` end to end (validation,
  conversion, stats, copying videos, the final open-and-check).

Prints a Markdown table of frames per second and each time relative to the full read
(target: conversion <= 1.5x the read).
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
    ap.add_argument("--episodes", type=int, default=6)
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--image-size", type=int, default=64)
    args = ap.parse_args()

    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_equicontact.datasets.convert import convert_dataset
    from lerobot_equicontact.datasets.synthetic import write_synthetic_world_dataset

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        write_synthetic_world_dataset("bench/world", tmp / "world", args.episodes, args.frames, args.image_size, seed=0)
        n = args.episodes * args.frames

        t = time.perf_counter()
        ds = LeRobotDataset("bench/world", root=tmp / "world")
        for i in range(len(ds)):
            ds[i]
        t_read = time.perf_counter() - t

        t = time.perf_counter()
        ds = LeRobotDataset("bench/world", root=tmp / "world")
        hf = ds.hf_dataset
        for i in range(len(hf)):
            hf[i]
        t_numeric = time.perf_counter() - t

        t = time.perf_counter()
        convert_dataset("bench/world", "bench/world_ee", root=tmp / "world", output_root=tmp / "ee", progress=False)
        t_convert = time.perf_counter() - t

    print(f"{n} frames ({args.episodes} episodes x {args.frames}), 2 cameras {args.image_size}x{args.image_size}, "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs\n")
    print("| pass | seconds | frames/s | time / full read |")
    print("|---|---:|---:|---:|")
    for name, sec in (("read (LeRobotDataset, with video decoding)", t_read), ("read, numeric columns only", t_numeric), ("convert", t_convert)):
        print(f"| {name} | {sec:.2f} | {n / sec:,.0f} | {sec / t_read:.2f}x |")


if __name__ == "__main__":
    main()
