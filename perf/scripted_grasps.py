"""The grasps the scripted pick makes in the ``pick_place`` scene: the peg's grasp frame in the TCP
frame at the switch to placing (``PickPlaceTask.grasp``), as translation (mm) and rotation vector
(deg) per seed, and the largest of each component. What ``pick_place.parallel_grasp`` assumes the
parallel jaws fix (``t_y``, the rotation about ``x`` and ``z``) should come out near zero. Also the
distance along the peg from the centroid of the external cameras' segmented peg cloud to the tip,
standing at reset and held at the switch (what the peg Diff-EDF's ``PEG_TIP_FROM_CENTROID`` approximates).

    MUJOCO_GL=egl OMP_NUM_THREADS=1 .venv/bin/python perf/scripted_grasps.py [--seeds 5000 5010] [--embodiment floating]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from lerobot_equicontact import geometry as geo  # noqa: E402
from lerobot_equicontact.envs import EquiContactEnv  # noqa: E402


def tip_below_centroid(env) -> tuple[float, int]:
    """mm from the segmented peg cloud's centroid to the tip face, along the peg (its grasp frame's z),
    and the cloud's number of points."""
    task = env.task_impl
    points, _ = env.point_cloud(body=task.object_body("peg"))
    local = geo.transform_points(geo.se3_inverse(task.peg_pose()), points.mean(0, keepdims=True))[0]
    return float(-local[2] * 1000.0), len(points)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs=2, default=[5000, 5010], metavar=("FIRST", "END"))
    ap.add_argument("--embodiment", default="floating", choices=["floating", "arm"])
    args = ap.parse_args()
    env = EquiContactEnv(task="pick_place", embodiment=args.embodiment, cameras=(), render_mode=None)
    task, rows = env.task_impl, []
    try:
        for seed in range(*args.seeds):
            obs, _ = env.reset(seed=seed)
            standing = tip_below_centroid(env)
            expert = task.make_expert(env, seed=seed)
            expert.reset(seed)
            for _ in range(env.max_episode_steps):
                if task.stage != "pick":
                    break
                obs, *_ = env.step(expert.act(obs))
            if task.stage == "pick":
                print(f"seed {seed}: no grasp within {env.max_episode_steps} steps")
                continue
            t, w = task.grasp[:3, 3] * 1000.0, np.degrees(geo.so3_log(task.grasp[:3, :3]))
            held = tip_below_centroid(env)
            rows.append(np.r_[t, w, standing, held])
            print(f"seed {seed}: t = {np.round(t, 2)} mm, rotation vector = {np.round(w, 3)} deg; "
                  f"centroid to tip {standing[0]:.1f} mm standing ({standing[1]} points), {held[0]:.1f} mm held ({held[1]} points)")
    finally:
        env.close()
    r = np.abs(np.array(rows))
    print(f"{len(rows)} grasps; max |t_x|, |t_y|, |t_z| = {r[:, 0].max():.3f}, {r[:, 1].max():.3f}, {r[:, 2].max():.3f} mm; "
          f"max |w_x|, |w_y|, |w_z| = {r[:, 3].max():.3f}, {r[:, 4].max():.3f}, {r[:, 5].max():.3f} deg; "
          f"centroid to tip: {r[:, 6].mean():.1f} mm standing, {r[:, 8].mean():.1f} mm held (means); points "
          f"{r[:, 7].min():.0f}-{r[:, 7].max():.0f} standing, {r[:, 9].min():.0f}-{r[:, 9].max():.0f} held")


if __name__ == "__main__":
    main()
