"""How far off the marker line a wiping path may run, per eraser orientation: the recipe probe behind
``ScriptedWipeExpert.pad_across_line`` (docs/env.md, "Wiping").

The wiping policies fail `incomplete` at a safe force (docs/results.md, "Screwing and wiping"): their
path strays from the line. This runs the scripted wiping expert with collect's DART execution noise
and its whole path shifted by a fixed distance in a random direction of the board plane (a policy
that mislocates the line), for the pad's long side along the line and across it, and prints the
success rate and the mean erased fraction per shift.

    MUJOCO_GL=egl python perf/wipe_pad_orientation.py --episodes 20 --shifts-mm 0 5 10 15 20
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from lerobot_equicontact.datasets.collect import DEFAULT_EXECUTION_NOISE  # noqa: E402
from lerobot_equicontact.envs import EquiContactEnv  # noqa: E402
from lerobot_equicontact.envs.execution_noise import ExecutionNoise  # noqa: E402


def run(across: bool, shift: float, episodes: int, seed: int, preset: str) -> tuple[int, float]:
    env = EquiContactEnv(task="wipe", embodiment="floating", cameras=(), render_mode=None, max_episode_steps=300)
    expert = env.task_impl.make_expert(env, seed=seed)
    expert.pad_across_line = across
    dart = ExecutionNoise(position_std=DEFAULT_EXECUTION_NOISE[0], rotation_std_deg=DEFAULT_EXECUTION_NOISE[1])
    ok, erased = 0, []
    for ep in range(episodes):
        episode_seed = seed * 100_003 + ep  # collect's seeding
        obs, info = env.reset(seed=episode_seed, options={"preset": preset})
        expert.reset(seed=episode_seed)
        dart.reset(seed=episode_seed)
        phi = np.random.default_rng(episode_seed).uniform(0, 2 * np.pi)  # the same shift for both orientations
        expert.offset = shift * np.array([np.cos(phi), np.sin(phi)])
        while True:
            obs, _, term, trunc, info = env.step(dart.perturb(expert.act(obs)))
            if term or trunc:
                break
        ok += bool(info["is_success"])
        erased.append(info["erased_fraction"])
    env.close()
    return ok, float(np.mean(erased))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--shifts-mm", type=float, nargs="+", default=[0, 5, 10, 15, 20])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", default="flat_in_dist")
    args = ap.parse_args()
    print(f"wipe expert, {args.preset}, DART noise {DEFAULT_EXECUTION_NOISE[0] * 1000:g} mm / "
          f"{DEFAULT_EXECUTION_NOISE[1]:g} deg, seeds {args.seed}*100003 + 0..{args.episodes - 1}")
    print("| path shift (mm) | long side along the line: success, erased | across the line: success, erased |")
    print("|---:|---|---|")
    t0 = time.perf_counter()
    for s in args.shifts_mm:
        cells = []
        for across in (False, True):
            ok, er = run(across, s / 1000.0, args.episodes, args.seed, args.preset)
            cells.append(f"{ok}/{args.episodes}, {er:.0%}")
        print(f"| {s:g} | {cells[0]} | {cells[1]} |", flush=True)
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
