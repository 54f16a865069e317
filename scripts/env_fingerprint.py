"""Fingerprint of the simulated env's behaviour: scripted-expert rollouts over embodiments, tasks,
controllers, presets and reference providers, hashed per step (observations incl. wrist pixels,
reward, termination, failure reason).

Used to show that a refactor of ``envs/`` is behaviour-identical:

    python scripts/env_fingerprint.py --out before.json      # on the old code
    python scripts/env_fingerprint.py --out after.json       # on the new code
    python scripts/env_fingerprint.py --compare before.json after.json

``--compare`` prints the first differing step of each case and exits 1 if any case differs.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

CASES = [
    # name, env kwargs, seed, steps
    ("floating-insert-gac-flat", dict(embodiment="floating", preset="flat_in_dist"), 0, 240),
    ("floating-insert-gac-tilted", dict(embodiment="floating", preset="tilted_30"), 1, 240),
    ("floating-insert-stiff-x90", dict(embodiment="floating", preset="x90", controller="stiff"), 2, 150),
    ("floating-insert-round-distractors", dict(embodiment="floating", preset="flat_ood", peg_shape="round",
                                               distractors=True), 3, 120),
    ("floating-insert-pose-noisy", dict(embodiment="floating", preset="y45", action_type="pose", reference="noisy"), 4, 90),
    ("floating-insert-registration", dict(embodiment="floating", preset="tilted_30", reference="registration"), 5, 30),
    ("arm-insert-gac-flat-ood", dict(embodiment="arm", preset="flat_ood"), 6, 150),
    ("floating-pick", dict(embodiment="floating", preset="flat_in_dist", task="pick"), 7, 200),
    ("arm-pick-tilted", dict(embodiment="arm", preset="tilted_30", task="pick"), 8, 120),
    ("floating-screw-tilted", dict(embodiment="floating", preset="tilted_30", task="screw"), 9, 200),
    ("floating-wipe-x90-wrist-light", dict(embodiment="floating", preset="x90", task="wipe", lighting="wrist"), 10, 150),
]


def run_case(kwargs: dict, seed: int, steps: int) -> list[str]:
    import gymnasium as gym
    import numpy as np

    import lerobot_equicontact.envs  # noqa: F401  (registers the Gym id)
    from lerobot_equicontact.envs.expert import ScriptedExpert
    from lerobot_equicontact.envs.pick_expert import ScriptedPickExpert
    from lerobot_equicontact.envs.registration import GYM_ID

    env = gym.make(GYM_ID, disable_env_checker=True, image_size=32, cameras=("wrist_left", "wrist_right"),
                   max_episode_steps=steps, **kwargs).unwrapped
    obs, info = env.reset(seed=seed)
    if kwargs.get("task") in ("screw", "wipe"):  # the task's own expert, as collect builds it
        expert = env.task_impl.make_expert(env, seed=seed)
        expert.reset(seed=seed)
    else:
        expert = (ScriptedPickExpert if kwargs.get("task") == "pick" else ScriptedExpert)(env)
        expert.reset()
    out = []

    def digest(obs, *extra) -> str:
        h = hashlib.sha256()
        for k in sorted(obs):
            v = obs[k]
            if isinstance(v, dict):
                for c in sorted(v):
                    h.update(np.ascontiguousarray(v[c]).tobytes())
            else:
                h.update(np.ascontiguousarray(v).tobytes())
        h.update(repr(extra).encode())
        return h.hexdigest()[:16]

    out.append(digest(obs, info.get("failure_reason")))
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(expert.act(obs))
        out.append(digest(obs, float(r), bool(term), bool(trunc), info.get("failure_reason")))
        if term or trunc:
            out.append(f"end:{info.get('failure_reason')}:{info.get('is_success')}")
            break
    env.close()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out")
    ap.add_argument("--compare", nargs=2)
    ap.add_argument("--only", help="run only the cases whose name contains this")
    args = ap.parse_args(argv)
    if args.compare:
        a, b = (json.load(open(p)) for p in args.compare)
        bad = 0
        for name in a:
            x, y = a[name], b.get(name)
            if x == y:
                print(f"same    {name} ({len(x)} steps, {x[-1]})")
                continue
            bad += 1
            if y is None:
                print(f"MISSING {name}")
                continue
            i = next((i for i, (p, q) in enumerate(zip(x, y)) if p != q), min(len(x), len(y)))
            print(f"DIFFERS {name}: first at step {i} of {len(x)}/{len(y)} ({x[-1]} vs {y[-1]})")
        return 1 if bad else 0
    res = {}
    for name, kwargs, seed, steps in CASES:
        if args.only and args.only not in name:
            continue
        res[name] = run_case(kwargs, seed, steps)
        print(name, len(res[name]), res[name][-1], flush=True)
    json.dump(res, open(args.out, "w"), indent=0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
