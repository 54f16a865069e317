"""Why a wiping episode stays short of 90 %: for each segment still inked at the end, was it never under
the pad (the path missed it) or under the pad only while the normal force was outside the erase band
(the press missed it)? Rolls out a trained wiping policy (or the scripted expert) on given seeds and
prints, per episode, the outcome and each missed segment's stroke, position along the stroke and
distance to the pad's path.

    MUJOCO_GL=egl HF_HUB_OFFLINE=1 .venv/bin/python perf/wipe_trace.py CKPT --preset flat_ood \
        --seeds 1001 1016 [--lighting world|wrist] [--image-size 64]
    ... perf/wipe_trace.py expert --seeds 1001 1016        # the scripted expert (collect's DART noise)

The policy runs as in the benchmark's rows (floating, exact frames, ``clip_actions``; PyTorch, not the
rows' ONNX Runtime backend, so a borderline episode can end the other way).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint", help="a pretrained_model folder, or 'expert'")
    ap.add_argument("--preset", default="flat_ood")
    ap.add_argument("--seeds", type=int, nargs="+", required=True)
    ap.add_argument("--lighting", default="world")
    ap.add_argument("--image-size", type=int, default=64, help="the policy's wrist-image side")
    ap.add_argument("--start-over-line", action="store_true",
                    help="probe: shift each episode's random start pose (board frame) by the expert's contact point, "
                         "as if a planner had placed the tool over the line's start")
    args = ap.parse_args()
    os.environ.setdefault("TQDM_DISABLE", "1")
    torch.set_num_threads(1)

    from lerobot_equicontact.envs.tasks import wipe as W
    from lerobot_equicontact.envs.wipe_expert import nearest_end_first, wipe_path

    traces: list[dict] = []
    orig = W.WipeTask.update

    def update(self):  # log the pad's pose, force and the segments geometrically under it, every env step
        orig(self)
        pad = self.env.ee_pose_in_platform()
        traces.append({"xy": pad[:2, 3].copy(), "z": float(pad[2, 3]), "f": self.normal_force, "under": self.segments_under_pad(),
                       "erased": self.erased.copy(), "vertices": self.vertices.copy(), "centres": self.centres.copy(),
                       "peak": self.peak_force})

    W.WipeTask.update = update

    if args.start_over_line:
        from lerobot_equicontact.envs.core import EquiContactEnv as _Core

        place = _Core._place

        def shifted_place(self, platform, start):  # the line is sampled before the tool is placed
            start = start.copy()
            start[:2, 3] += wipe_path(nearest_end_first(self.task_impl.vertices, start[:2, 3]))[0]
            return place(self, platform, start)

        _Core._place = shifted_place

    if args.checkpoint == "expert":
        from lerobot_equicontact.datasets.collect import DEFAULT_EXECUTION_NOISE
        from lerobot_equicontact.envs import EquiContactEnv
        from lerobot_equicontact.envs.execution_noise import ExecutionNoise

        env = EquiContactEnv(task="wipe", preset=args.preset, embodiment="floating", cameras=(), render_mode=None)
        expert = env.task_impl.make_expert(env, seed=0)
        dart = ExecutionNoise(position_std=DEFAULT_EXECUTION_NOISE[0], rotation_std_deg=DEFAULT_EXECUTION_NOISE[1])

        def run(seed):  # the evaluation seed as the episode seed, with collect's DART noise
            obs, info = env.reset(seed=seed)
            expert.reset(seed=seed)
            dart.reset(seed=seed)
            while True:
                obs, _, term, trunc, info = env.step(dart.perturb(expert.act(obs)))
                if term or trunc:
                    return bool(info["is_success"]), env.task_impl
    else:
        from lerobot.configs.policies import PreTrainedConfig
        from lerobot.envs.configs import EnvConfig
        from lerobot.envs.factory import make_env, make_env_pre_post_processors
        from lerobot.policies.factory import make_policy, make_pre_post_processors
        from lerobot.scripts.lerobot_eval import rollout

        import lerobot_equicontact  # noqa: F401  (registers the env and policy types)

        ckpt = Path(args.checkpoint)
        env_cfg = EnvConfig.get_choice_class("equicontact_pih")(
            task="wipe", preset=args.preset, policy_frame="ee", reference="ground_truth", embodiment="floating",
            image_size=args.image_size, clip_actions=True, lighting=args.lighting)
        pc = PreTrainedConfig.from_pretrained(ckpt)
        pc.pretrained_path = ckpt
        pc.device = "cpu"
        policy = make_policy(pc, env_cfg=env_cfg).eval()
        pre, post = make_pre_post_processors(policy_cfg=pc, pretrained_path=str(ckpt),
                                             preprocessor_overrides={"device_processor": {"device": "cpu"}})
        env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=pc)
        vec = next(iter(next(iter(make_env(env_cfg, n_envs=1).values())).values()))
        env = vec.envs[0].unwrapped

        def run(seed):
            ret = rollout(vec, policy, env_pre, env_post, pre, post, seeds=[seed])
            return bool(ret["success"][0].any()), env.task_impl

    summary = []
    for seed in args.seeds:
        traces.clear()
        ok, _ = run(seed)
        # the vector env may reset after the last step: keep the episode's own steps (its first line)
        traces[:] = [t for t in traces if np.array_equal(t["vertices"], traces[0]["vertices"])]
        last = traces[-1]
        erased, centres, vertices = last["erased"], last["centres"], last["vertices"]
        xy = np.array([t["xy"] for t in traces])
        f = np.array([t["f"] for t in traces])
        under = np.array([t["under"] for t in traces])
        in_band = (f >= W.ERASE_FORCE_MIN) & (f <= W.ERASE_FORCE_MAX)
        contact = f > 0
        print(f"seed {seed} {args.preset}: success {ok}, erased {erased.mean():.2f}, steps {len(traces)}, "
              f"peak force {last["peak"]:.1f} N, in-band samples {in_band.mean():.2f}, "
              f"contact samples {contact.mean():.2f}, median force in contact "
              f"{np.median(f[contact]) if contact.any() else 0:.1f} N")
        print(f"  line (board frame, mm): {np.round(vertices * 1000, 1).tolist()}")
        first = np.argmax(contact) if contact.any() else None
        if first is not None:
            start = wipe_path(nearest_end_first(vertices, xy[0]))[0]  # where the expert's pad meets the board
            d_start, d_centre = np.linalg.norm(xy[first] - start), np.linalg.norm(xy[first])
            summary.append((ok, d_start, d_centre, np.linalg.norm(start)))
            print(f"  first contact at step {first}, pad at {np.round(xy[first] * 1000, 1).tolist()} mm: "
                  f"{d_start * 1000:.1f} mm from the expert's contact point, {d_centre * 1000:.1f} mm from the board centre")
        for k in np.flatnonzero(~erased):
            stroke, pos = divmod(int(k), W.SEGMENTS_PER_STROKE)
            ever = under[:, k].any()
            why = "under the pad only out of the force band" if ever else "never under the pad"
            d = np.linalg.norm(xy - centres[k], axis=1)
            print(f"  missed segment {k:2d} (stroke {stroke}, {pos + 1}/{W.SEGMENTS_PER_STROKE}): {why}; "
                  f"closest pad centre {d.min() * 1000:.1f} mm (force then {f[d.argmin()]:.1f} N)")

    if summary:
        a = np.array(summary, dtype=float)
        print(f"\n{len(a)} episodes with contact ({int(a[:, 0].sum())} succeeded): first contact, median distance to the "
              f"expert's contact point {np.median(a[:, 1]) * 1000:.1f} mm, to the board centre {np.median(a[:, 2]) * 1000:.1f} mm "
              f"(the expert's contact point itself: median {np.median(a[:, 3]) * 1000:.1f} mm from the centre)")
        print("| outcome | episodes | first contact to the expert's contact point (median, mm) | to the board centre (median, mm) |")
        print("|---|---:|---:|---:|")
        for name, m in (("succeeded", a[:, 0] == 1), ("failed", a[:, 0] == 0)):
            if m.any():
                print(f"| {name} | {int(m.sum())} | {np.median(a[m, 1]) * 1000:.1f} | {np.median(a[m, 2]) * 1000:.1f} |")


if __name__ == "__main__":
    main()
