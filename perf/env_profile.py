"""Where an env step goes: cProfile of the scripted expert's rollout, top functions by own time.

    MUJOCO_GL=egl python perf/env_profile.py [--embodiment arm] [--cameras 2] [--size 128] [--steps 120]

Prints env steps/s without the profiler first, then the profile (own time per function: rendering
is ``mjr_render`` + ``mjr_readPixels``, the arm's operational-space law ``inner_control.torques``).
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import time

os.environ.setdefault("MUJOCO_GL", "egl")

from lerobot_equicontact.envs import EquiContactEnv, ScriptedExpert  # noqa: E402

CAMERAS = ("wrist_left", "wrist_right", "external_left", "external_right")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--embodiment", default="arm")
    ap.add_argument("--cameras", type=int, default=2)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--steps", type=int, default=120)
    ap.add_argument("--top", type=int, default=14)
    args = ap.parse_args()
    env = EquiContactEnv(embodiment=args.embodiment, cameras=CAMERAS[: args.cameras], image_size=args.size)
    expert = ScriptedExpert(env)
    state = {"obs": env.reset(seed=0)[0]}
    expert.reset(seed=0)

    def rollout() -> None:
        for i in range(args.steps):
            state["obs"], _, term, trunc, _ = env.step(expert.act(state["obs"]))
            if term or trunc:
                state["obs"], _ = env.reset(seed=i)
                expert.reset(seed=i)

    for _ in range(3):  # warm-up: renderer creation
        state["obs"], *_ = env.step(expert.act(state["obs"]))
    t = time.perf_counter()
    rollout()
    rate = args.steps / (time.perf_counter() - t)
    print(f"{args.embodiment}, {args.cameras} camera(s) at {args.size}: {rate:.1f} env steps/s = {rate / 30:.2f}x real time, "
          f"{1e3 / rate:.1f} ms per step")
    profiler = cProfile.Profile()
    profiler.runcall(rollout)
    pstats.Stats(profiler).sort_stats("tottime").print_stats(args.top)
    env.close()


if __name__ == "__main__":
    main()
