"""Why a trained policy's episodes fail: the env's ``failure_reason`` and task state per episode.

``lerobot-eval`` keeps success and reward per episode, not why an episode failed. This script
reruns chosen seeds of a benchmark row in-process, the way ``lerobot-eval`` runs them
(``make_policy``, the saved pre/post-processors, the env's processors, LeRobot's ``rollout``,
episode ``i`` seeded ``first_seed + i``), and prints one line per episode: success, steps, the
env's failure reason and the task's own state (screwing: thread engaged, turns, peak sustained
force and twist torque; wiping: erased fraction, peak pad force; insertion: tip depth and lateral
error)::

    MUJOCO_GL=egl HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1 .venv/bin/python perf/task_failures.py \\
        outputs/benchmark/train/equicontact_screw/checkpoints/last/pretrained_model \\
        --task screw --preset flat_ood --seeds 1001 1003 --policy-frame ee

``--policy-frame world_wrench`` for the CompACT baselines. The benchmark's small-budget env
settings (floating gripper, 64x64 cameras, ``clip_actions``, world light) are the defaults; the task
recipes' settings are flags (``--lighting wrist``, ``--platform-surface``, ``--temporal-ensemble-coeff``). ``--trace-every K``
also prints every K-th step: the tool's yaw about the platform's z and the commanded one (the
action's pose, deg), the tip depth (mm), the wrist torque about the tool axis and, for screwing,
whether the thread is engaged and its turns.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

TASK_KEYS = {
    "insert": ("tip_depth", "tip_lateral_error", "max_force"),
    "screw": ("thread_engaged", "cross_threaded", "thread_turns", "peak_sustained_wrist_force", "peak_twist_torque"),
    "wipe": ("erased_fraction", "peak_normal_force"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--task", default="insert", choices=sorted(TASK_KEYS))
    ap.add_argument("--preset", default="flat_ood")
    ap.add_argument("--seeds", type=int, nargs="+", required=True)
    ap.add_argument("--policy-frame", default="ee", choices=("ee", "world_wrench", "world"))
    ap.add_argument("--embodiment", default="floating")
    ap.add_argument("--image-size", type=int, default=64)
    ap.add_argument("--lighting", default="world", choices=("world", "wrist"), help="the env's lighting (screwing and "
                    "wiping's CPU recipes: wrist)")
    ap.add_argument("--platform-surface", action="store_true", help="the plate around the board (wiping's CPU recipe)")
    ap.add_argument("--temporal-ensemble-coeff", type=float, default=None,
                    help="override the checkpoint's ensembling coefficient (wiping's CPU recipe: -0.1)")
    ap.add_argument("--trace-every", type=int, default=0, metavar="K", help="print every K-th step's state (0: off)")
    args = ap.parse_args()

    import numpy as np
    import torch
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.factory import make_env, make_env_pre_post_processors
    from lerobot.policies.factory import make_policy, make_pre_post_processors
    from lerobot.scripts.lerobot_eval import rollout

    from lerobot_equicontact.envs.configs import EquiContactPegInHoleEnvConfig

    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    reference = {"reference": "ground_truth"} if args.policy_frame == "ee" else {}
    env_cfg = EquiContactPegInHoleEnvConfig(preset=args.preset, task=args.task, policy_frame=args.policy_frame,
                                            embodiment=args.embodiment, image_size=args.image_size,
                                            clip_actions=True, lighting=args.lighting,
                                            platform_surface=args.platform_surface, **reference)
    cfg = PreTrainedConfig.from_pretrained(args.checkpoint)
    if args.temporal_ensemble_coeff is not None:
        cfg.temporal_ensemble_coeff = args.temporal_ensemble_coeff
    cfg.pretrained_path, cfg.device = args.checkpoint, "cpu"
    policy = make_policy(cfg, env_cfg=env_cfg)
    policy.eval()
    pre, post = make_pre_post_processors(policy_cfg=cfg, pretrained_path=str(args.checkpoint),
                                         preprocessor_overrides={"device_processor": {"device": "cpu"}})
    env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=cfg)
    vec = next(iter(next(iter(make_env(env_cfg, n_envs=1).values())).values()))
    env = vec.envs[0].unwrapped
    last: dict = {}
    env_step = env.step

    import math

    from lerobot_equicontact import geometry as geo

    def yaw_deg(g_in_platform):  # the z angle of the extrinsic x-y-z Euler angles
        return math.degrees(float(geo.matrix_to_euler_xyz(g_in_platform[:3, :3])[2]))

    def step(action):  # keep the last step's info: the vector env resets the env once the episode ends
        tracing = args.trace_every and (last.get("k", 0) + 1) % args.trace_every == 0
        g_d = env.parse_full_action(action)[0] if tracing else None  # the commanded pose, before stepping
        out = env_step(action)
        last["info"] = out[4]
        k = last["k"] = last.get("k", 0) + 1
        if tracing:
            with geo.checks_disabled():
                cmd = geo.se3_inverse(env.platform_pose) @ g_d
            ee = env.ee_pose_in_platform()
            task = env.task_impl
            extra = f"  engaged={int(task.engaged)} turns={task.turns():+.3f}" if args.task == "screw" else ""
            print(f"  step {k:3d}: yaw {yaw_deg(ee):+7.1f} cmd {yaw_deg(cmd):+7.1f} deg  depth {ee[2, 3] * 1000:+6.1f} "
                  f"cmd {cmd[2, 3] * 1000:+6.1f} mm  m_z {out[0]['wrench'][5]:+.3f} N m{extra}", flush=True)
        return out

    env.step = step
    try:
        for seed in args.seeds:
            last["k"] = 0
            with torch.no_grad():
                ret = rollout(vec, policy, env_pre, env_post, pre, post, seeds=[seed])
            done = ret["done"][0].cpu().numpy().astype(bool)
            steps = int(np.argmax(done)) + 1 if done.any() else len(done)
            info = last["info"]  # the env's info at the episode's last step
            reason = "success" if bool(ret["success"][0].any()) else str(info["failure_reason"])
            state = "  ".join(f"{k}={info[k]:.3f}" if isinstance(info[k], float) else f"{k}={info[k]}"
                              for k in TASK_KEYS[args.task] if k in info)
            print(f"seed {seed}: {reason:<14s} steps {steps:3d}  {state}", flush=True)
    finally:
        vec.close()


if __name__ == "__main__":
    main()
