"""Tolerance curve (issue #13, step 1): insertion success vs the size of the reference-frame error.

Every trained G-CompACT checkpoint given with ``--policy NAME=CKPT`` is evaluated in-process on
``--preset`` (default ``flat_ood``) with the benchmark's small-budget env settings (floating
gripper, 64x64 wrist cameras, ``clip_actions``, 300-step episodes; ``--env.policy_frame=ee``), the
way ``lerobot-eval`` loads it (``make_policy``, the saved pre/post-processors, the env's
processors, LeRobot's ``rollout``). The reference frame is the ground truth offset by a **fixed
magnitude in a random direction** (``lerobot_equicontact.reference.offset.FixedOffsetReference``):
exactly ``p`` mm along a random unit vector and ``r`` deg about a random unit axis, both in the
reference frame's own axes, right-multiplied (``g_ref' = g_ref @ delta``, as the training-noise
step draws it). Episode ``i`` of every point and every policy uses env seed ``first_seed + i``, so
the platform pose, the start pose and the offset *directions* are the same everywhere; only the
magnitudes change. An extra point ``paper`` draws the paper's training noise per episode
(uniform +-20 mm per world axis, +-8 deg per Euler angle, right-multiplied: the env's ``noisy``
provider, ``NoisyGroundTruthReference``).

Grids: ``--grid cross`` (default) = the position sweep at 0 deg, the rotation sweep at 0 mm and the
"diagonal" pairs (i-th position with i-th rotation); ``--grid full`` = every combination.

Outputs under ``--out``: ``tolerance.csv`` (one row per episode: policy, point, seed, success,
steps, measured reference error), ``tolerance.md`` (success table, one column per policy) and
``tolerance.png``.

    MUJOCO_GL=egl HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1 .venv/bin/python perf/tolerance_curve.py \\
        --policy aux=train/aux/checkpoints/last/pretrained_model --policy noise=... --episodes 10 --out tolerance
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

PAPER_POINT = "paper"


def grid_points(positions_mm: list[float], rotations_deg: list[float], grid: str, paper: bool) -> list[tuple]:
    """``[(label, position_mm, rotation_deg)]``; ``(PAPER_POINT, nan, nan)`` for the paper's noise."""
    if grid == "full":
        pairs = [(p, r) for r in rotations_deg for p in positions_mm]
    else:
        pairs = [(p, 0.0) for p in positions_mm] + [(0.0, r) for r in rotations_deg]
        pairs += list(zip(positions_mm, rotations_deg))
    seen, points = set(), []
    for p, r in pairs:
        if (p, r) not in seen:
            seen.add((p, r))
            points.append((f"{p:g} mm / {r:g} deg", float(p), float(r)))
    if paper:
        points.append((PAPER_POINT, float("nan"), float("nan")))
    return points


def reference_error(env) -> tuple[float, float]:
    """``(mm, deg)`` of the env's reference frame against the true one right after reset."""
    from lerobot_equicontact.reference.evaluation import reference_error as frame_error

    return frame_error(env.reference_pose, env.platform_pose)


def evaluate(name: str, ckpt: Path, points: list[tuple], episodes: int, first_seed: int, env_kwargs: dict,
             preset: str, writer, log) -> None:
    import torch
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.factory import make_env, make_env_pre_post_processors
    from lerobot.policies.factory import make_policy, make_pre_post_processors
    from lerobot.scripts.lerobot_eval import rollout

    from lerobot.envs.configs import EnvConfig
    from lerobot_equicontact.reference.ground_truth import NoisyGroundTruthReference
    from lerobot_equicontact.reference.offset import FixedOffsetReference

    import lerobot_equicontact  # noqa: F401  (registers equicontact_pih with LeRobot's env registry)

    cls = EnvConfig.get_choice_class("equicontact_pih")
    if "embodiment" in {f.name for f in dataclasses.fields(cls)}:  # the env's name for the former `variant`
        env_kwargs = {("embodiment" if k == "variant" else k): v for k, v in env_kwargs.items()}
    env_cfg = cls(preset=preset, policy_frame="ee", reference="ground_truth", **env_kwargs)
    policy_cfg = PreTrainedConfig.from_pretrained(ckpt)
    policy_cfg.pretrained_path = Path(ckpt)
    policy_cfg.device = "cpu"
    policy = make_policy(policy_cfg, env_cfg=env_cfg)
    policy.eval()
    pre, post = make_pre_post_processors(policy_cfg=policy_cfg, pretrained_path=str(ckpt),
                                         preprocessor_overrides={"device_processor": {"device": "cpu"}})
    env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=policy_cfg)
    envs = make_env(env_cfg, n_envs=1)
    vec = next(iter(next(iter(envs.values())).values()))
    env = vec.envs[0].unwrapped
    try:
        for label, pos_mm, rot_deg in points:
            if label == PAPER_POINT:
                env.reference_provider = NoisyGroundTruthReference(0.02, 8.0)
            else:
                env.reference_provider = FixedOffsetReference(pos_mm / 1000.0, rot_deg)
            t0, wins = time.perf_counter(), 0
            for i in range(episodes):
                seed = first_seed + i
                with torch.no_grad():
                    ret = rollout(vec, policy, env_pre, env_post, pre, post, seeds=[seed])
                success = bool(ret["success"][0].any())
                done = ret["done"][0].cpu().numpy().astype(bool)
                steps = int(np.argmax(done)) + 1 if done.any() else len(done)
                err_mm, err_deg = reference_error(env)  # set at this episode's reset, kept until the next
                wins += success
                writer.writerow([name, label, "" if np.isnan(pos_mm) else pos_mm, "" if np.isnan(rot_deg) else rot_deg,
                                 seed, int(success), steps, f"{err_mm:.3f}", f"{err_deg:.3f}"])
            log(f"{name:>10s}  {label:>18s}: {wins}/{episodes}  ({time.perf_counter() - t0:.0f} s)")
    finally:
        vec.close()


def summarize(csv_path: Path) -> tuple[list[str], list[str], dict]:
    rows = list(csv.DictReader(open(csv_path)))
    names = list(dict.fromkeys(r["policy"] for r in rows))
    labels = list(dict.fromkeys(r["point"] for r in rows))
    table = {}
    for r in rows:
        wins, n = table.get((r["policy"], r["point"]), (0, 0))
        table[(r["policy"], r["point"])] = (wins + int(r["success"]), n + 1)
    return names, labels, table


def markdown(csv_path: Path) -> str:
    names, labels, table = summarize(csv_path)
    lines = ["| reference error (fixed magnitude, random direction) | " + " | ".join(names) + " |",
             "|---|" + "---:|" * len(names)]
    for label in labels:
        shown = "paper's noise per episode (U ±20 mm, ±8 deg)" if label == PAPER_POINT else label
        cells = [f"{table[(n, label)][0]} / {table[(n, label)][1]}" if (n, label) in table else "-" for n in names]
        lines.append(f"| {shown} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(csv_path: Path, png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(open(csv_path)))
    names = list(dict.fromkeys(r["policy"] for r in rows))
    fig, axes = plt.subplots(1, 2, figsize=(8, 3), dpi=80, sharey=True)
    for ax, (key, other, unit) in zip(axes, [("position_mm", "rotation_deg", "mm"), ("rotation_deg", "position_mm", "deg")]):
        for n in names:
            acc: dict[float, list[int]] = {}
            for r in rows:
                if r["policy"] == n and r[key] != "" and float(r[other] or "nan") == 0.0:
                    acc.setdefault(float(r[key]), []).append(int(r["success"]))
            xs = sorted(acc)
            ax.plot(xs, [np.mean(acc[x]) for x in xs], marker="o", label=n)
        ax.set_xlabel(f"reference {key.split('_')[0]} error ({unit}), other error 0", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("success rate", fontsize=8)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policy", action="append", default=[], metavar="NAME=CKPT",
                    help="a G-CompACT checkpoint (pretrained_model directory); repeat for several")
    ap.add_argument("--from-csv", type=Path, nargs="+", default=None, metavar="CSV",
                    help="evaluate nothing: merge these tolerance.csv files (of runs with the same seeds) into "
                         "--out and write its table and plot")
    ap.add_argument("--episodes", type=int, default=10, help="episodes per point (seeds first_seed..)")
    ap.add_argument("--first-seed", type=int, default=1000)
    ap.add_argument("--preset", default="flat_ood")
    ap.add_argument("--positions-mm", type=float, nargs="*", default=[0, 2, 5, 10, 20])
    ap.add_argument("--rotations-deg", type=float, nargs="*", default=[0, 2, 4, 8, 16])
    ap.add_argument("--grid", choices=["cross", "full"], default="cross")
    ap.add_argument("--no-paper", action="store_true", help="skip the paper-noise point")
    ap.add_argument("--image-size", type=int, default=64)
    ap.add_argument("--embodiment", "--variant", dest="variant", default="floating",
                    help="the env's embodiment, floating gripper or arm (--variant: the old name)")
    ap.add_argument("--episode-length", type=int, default=None, help="env steps per episode (default: the env's 300)")
    ap.add_argument("--out", type=Path, default=Path("tolerance"))
    args = ap.parse_args(argv)
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    os.environ.setdefault("TQDM_DISABLE", "1")  # LeRobot's per-rollout progress bars
    import torch

    torch.set_num_threads(1)
    if args.from_csv:
        args.out.mkdir(parents=True, exist_ok=True)
        rows = [line for i, f in enumerate(args.from_csv) for line in open(f).read().splitlines()[(1 if i else 0):] if line]
        (args.out / "tolerance.csv").write_text("\n".join(rows) + "\n")
        md = markdown(args.out / "tolerance.csv")
        (args.out / "tolerance.md").write_text(md)
        plot(args.out / "tolerance.csv", args.out / "tolerance.png")
        print(md, flush=True)
        return 0
    if not args.policy:
        print("error: --policy NAME=CHECKPOINT_DIR is required (or --from-csv)", file=sys.stderr)
        return 2
    policies = []
    for item in args.policy:
        name, sep, path = item.partition("=")
        if not sep or not Path(path).is_dir():
            print(f"error: --policy {item!r}: expected NAME=CHECKPOINT_DIR (an existing pretrained_model directory)",
                  file=sys.stderr)
            return 2
        policies.append((name, Path(path)))
    points = grid_points(args.positions_mm, args.rotations_deg, args.grid, not args.no_paper)
    env_kwargs = {"variant": args.variant, "image_size": args.image_size, "clip_actions": True}
    if args.episode_length:
        env_kwargs["episode_length"] = args.episode_length
    args.out.mkdir(parents=True, exist_ok=True)
    csv_path = args.out / "tolerance.csv"
    t0 = time.perf_counter()
    with open(csv_path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["policy", "point", "position_mm", "rotation_deg", "seed", "success", "steps",
                         "measured_position_err_mm", "measured_rotation_err_deg"])
        for name, ckpt in policies:
            evaluate(name, ckpt, points, args.episodes, args.first_seed, env_kwargs, args.preset, writer,
                     lambda s: (print(s, flush=True), f.flush()))
    md = markdown(csv_path)
    (args.out / "tolerance.md").write_text(md)
    plot(csv_path, args.out / "tolerance.png")
    print(md + f"\n{len(policies)} policies x {len(points)} points x {args.episodes} episodes in "
          f"{time.perf_counter() - t0:.0f} s -> {args.out}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
