"""The full pick-and-place pipeline (paper Algorithm 1): two trained policies chained in one
``task="pick_place"`` episode, with the success table and the failure cases of the paper's table.

:class:`ChainedPolicy` runs one stage policy per stage of the env (``observation.stage``: 0 pick,
1 place). Each stage policy is loaded the way ``lerobot-eval`` loads a checkpoint (``make_policy``
from the pretrained config with the env config of its own task, ``make_pre_post_processors`` from
its saved pipelines) and keeps its own normalisation, prompt and action queue; at the switch the
new stage's policy is reset (its temporal ensembler starts fresh) and starts once the hand has moved
near the new reference frame (Algorithm 1, step 3: :data:`APPROACH_HEIGHT`). A stage policy whose action
lacks the task's gripper column (the placing G-CompACT, trained on ``task="insert"``) gets the
closed gripper command appended. Both stages share the env's processors (world <-> end-effector
frame against ``observation.reference_pose``, which the env re-estimates at the switch).

:func:`run_pick_place` evaluates it: one env, episode ``i`` with seed ``first_seed + i``, the
per-episode outcome (stage reached, failure reason, grasp offset, peaks) as a CSV, a markdown
table, ``eval_info.json`` and the first episodes' videos.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UserError

#: the prompt each stage's policy is given (``observation["task"]``), the first of its prompt set
STAGE_PROMPT_SETS = ("pih_pick", "pih_place")
#: the task each stage's policy was trained on (its features: ``make_policy`` takes them from it)
STAGE_TASKS = ("pick", "insert")
CLOSED_GRIPPER = 1.0


@dataclass
class StagePolicy:
    policy: Any
    preprocessor: Any
    postprocessor: Any
    prompt: str
    action_dim: int


def load_stage_policy(path: str | Path, stage: int, env_kwargs: dict, device: str = "cpu",
                      field: str = "--pick-policy") -> StagePolicy:
    """Load one stage's checkpoint (a ``pretrained_model`` folder) as ``lerobot-eval`` would."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    from ..envs.configs import EquiContactEnvConfig
    from ..prompts import PROMPT_SETS

    path = Path(path)
    if not (path / "config.json").is_file():
        raise UserError(f"{field}: {str(path)!r} has no config.json; pass a trained policy's pretrained_model folder "
                        "(e.g. outputs/train/checkpoints/last/pretrained_model).")
    cfg = PreTrainedConfig.from_pretrained(path)
    cfg.pretrained_path = path
    cfg.device = device
    stage_env = EquiContactEnvConfig(task=STAGE_TASKS[stage], policy_frame="ee", **env_kwargs)
    policy = make_policy(cfg, env_cfg=stage_env)
    policy.eval()
    pre, post = make_pre_post_processors(policy_cfg=cfg, pretrained_path=str(path),
                                         preprocessor_overrides={"device_processor": {"device": device}})
    dim = int(cfg.output_features["action"].shape[0])
    return StagePolicy(policy, pre, post, PROMPT_SETS[STAGE_PROMPT_SETS[stage]][0], dim)


#: Algorithm 1, step 3 ("move the end-effector near the reference frame and initialize G-CompACT"):
#: before a later stage's policy starts, the hand moves (HIGH gains, bounded speed, the scripted
#: experts' 8 cm/s and 45 deg/s) to APPROACH_HEIGHT above the stage's (estimated) reference frame,
#: aligned with it — the middle of the start poses the placing policy was trained from
#: (``presets.START_HEIGHT_RANGE``); the policy takes over once the hand is within APPROACH_TOL.
APPROACH_HEIGHT = 0.045
TRANSIT_SPEED = 0.08  # m/s
TRANSIT_ANGULAR_SPEED = float(np.deg2rad(45.0))  # rad/s
APPROACH_TOL = (0.003, float(np.deg2rad(3.0)))  # m, rad


class ChainedPolicy:
    """``select_action(batch)`` with the stage policy of ``batch["observation.stage"]`` (module
    docstring); a stage after the first starts with the transit of :data:`APPROACH_HEIGHT`."""

    def __init__(self, stages: list[StagePolicy], action_dim: int, fps: float = 30.0):
        for i, s in enumerate(stages):
            if s.action_dim not in (action_dim, action_dim - 1):
                raise UserError(f"{('--pick-policy', '--place-policy')[i]}: the policy outputs {s.action_dim} action numbers; "
                                f"the {STAGE_TASKS[i]} stage needs {action_dim - 1} (end-effector frame) or {action_dim} "
                                "(with the gripper command): train it on a converted (end-effector frame) dataset of that task.")
        self.stages = stages
        self.action_dim = action_dim
        self.dt = 1.0 / fps
        self.reset()

    def reset(self) -> None:
        self.stage = -1
        self.in_transit = False
        self.transit_steps = 0
        self._cmd = None  # the transit's commanded pose, in the reference frame

    def _transit_action(self, batch: dict):
        """One transit step as an EE-frame action ``[p, rotvec, log10 HIGH gains, gripper closed]``,
        computed in the reference frame from the measured ``observation.ee_pose_in_ref`` only (the
        estimate, no privileged state): equivariant like the policies. Returns None on arrival."""
        import torch

        from .. import geometry as geo
        from ..control import GainMode, encode_gains, gains_for
        from ..datasets import schema
        from ..envs.expert import step_towards

        h = geo.pos_rot6d_to_pose(batch[schema.EE_POSE_IN_REF][0].detach().cpu().double().numpy())
        goal = geo.make_pose(np.eye(3), np.array([0.0, 0.0, -APPROACH_HEIGHT]))
        if self._cmd is None:
            self._cmd = h.copy()
        with geo.checks_disabled():
            rot_err = float(np.linalg.norm(geo.so3_log(h[:3, :3].T @ goal[:3, :3])))
        if (np.allclose(self._cmd, goal, atol=1e-9) and np.linalg.norm(h[:3, 3] - goal[:3, 3]) < APPROACH_TOL[0]
                and rot_err < APPROACH_TOL[1]):
            return None
        self._cmd = step_towards(self._cmd, goal, TRANSIT_SPEED * self.dt, TRANSIT_ANGULAR_SPEED * self.dt)
        with geo.checks_disabled():
            rel = geo.pose_to_pos_rotvec(geo.se3_inverse(h) @ self._cmd)
        a = np.concatenate([rel, encode_gains(gains_for(GainMode.HIGH)), [CLOSED_GRIPPER]])
        return torch.as_tensor(a[None, : self.action_dim], dtype=torch.float32)

    def select_action(self, batch: dict) -> Any:
        import torch

        stage = int(round(float(batch["observation.stage"].reshape(-1)[0])))
        s = self.stages[stage]
        if stage != self.stage:
            s.policy.reset()
            self.stage, self.in_transit, self._cmd = stage, stage > 0, None
        if self.in_transit:
            action = self._transit_action(batch)
            if action is not None:
                self.transit_steps += 1
                return action
            self.in_transit = False
        batch = dict(batch)
        batch["task"] = [s.prompt] * int(batch["observation.stage"].shape[0])
        with torch.inference_mode():
            action = s.postprocessor(s.policy.select_action(s.preprocessor(batch)))
        if action.shape[-1] == self.action_dim - 1:
            action = torch.cat([action, torch.full_like(action[..., :1], CLOSED_GRIPPER)], dim=-1)
        return action


def _batched(obs: dict) -> dict:
    out = {}
    for k, v in obs.items():
        out[k] = _batched(v) if isinstance(v, dict) else np.asarray(v)[None]
    return out


def run_episode(env, policy: ChainedPolicy, env_pre, env_post, seed: int, render: bool = False) -> tuple[dict, list]:
    """One chained episode; returns the final ``info`` (plus ``steps``) and the rendered frames."""
    from lerobot.envs.utils import preprocess_observation
    from lerobot.utils.constants import ACTION

    obs, info = env.reset(seed=seed)
    policy.reset()
    frames = [env.render()] if render else []
    steps = 0
    while True:
        batch = preprocess_observation(_batched(obs))
        batch = env_pre(batch)
        action = policy.select_action(batch)
        action = env_post({ACTION: action})[ACTION]
        obs, _, terminated, truncated, info = env.step(action.to("cpu").numpy()[0])
        steps += 1
        if render:
            frames.append(env.render())
        if terminated or truncated:
            break
    info = dict(info)
    info["steps"] = steps
    return info, frames


CSV_FIELDS = ("episode", "seed", "success", "failure_reason", "picked", "switch_step", "transit_steps", "steps",
              "grasp_offset_mm", "pick_ref_error_mm", "pick_ref_error_deg", "place_ref_error_mm", "place_ref_error_deg",
              "place_platform_error_mm", "place_platform_error_deg", "held_peg_error_mm", "held_peg_error_deg",
              "peg_tip_depth_mm", "peg_tip_lateral_mm", "max_force_n")


def episode_row(i: int, seed: int, info: dict, transit_steps: int = 0) -> dict:
    g = np.asarray(info["grasp"])
    errors, objects = info["reference_errors"], info["object_errors"]
    return {
        "episode": i, "seed": seed, "success": int(bool(info["is_success"])),
        "failure_reason": info["failure_reason"] or "", "picked": int(info["switch_step"] >= 0),
        "switch_step": int(info["switch_step"]), "transit_steps": int(transit_steps), "steps": int(info["steps"]),
        "grasp_offset_mm": f"{float(np.linalg.norm(g[:3, 3])) * 1000:.2f}",
        # the env's reference estimates against the true frames: the pick frame at reset, the place frame at the switch
        **{f"{stage}_ref_error_{unit}": (f"{errors[k][j]:.2f}" if k < len(errors) else "")
           for k, stage in enumerate(("pick", "place")) for j, unit in enumerate(("mm", "deg"))},
        # with point-cloud providers, the place frame's inputs: the platform and the held peg (its raw estimate)
        **{f"{name}_error_{unit}": (f"{objects[k][j + 1]:.2f}" if k < len(objects) else "")
           for k, name in ((1, "place_platform"), (2, "held_peg")) for j, unit in enumerate(("mm", "deg"))},
        "peg_tip_depth_mm": f"{info['peg_tip_depth'] * 1000:.1f}", "peg_tip_lateral_mm": f"{info['peg_tip_lateral'] * 1000:.2f}",
        "max_force_n": f"{info['max_force']:.1f}",
    }


def summarize(rows: list[dict]) -> dict:
    """Success count, pick successes, and the failure cases by stage and reason."""
    n = len(rows)
    fails: dict[str, int] = {}
    for r in rows:
        if not r["success"]:
            fails[r["failure_reason"] or "unknown"] = fails.get(r["failure_reason"] or "unknown", 0) + 1
    return {"episodes": n, "successes": sum(r["success"] for r in rows), "picked": sum(r["picked"] for r in rows),
            "failures": dict(sorted(fails.items()))}


def report_markdown(summary: dict, label: str) -> str:
    n = summary["episodes"]
    fails = ", ".join(f"{k} {v}" for k, v in summary["failures"].items()) or "-"
    return ("| pipeline | picked | placed (success) | failure cases |\n|---|---:|---:|---|\n"
            f"| {label} | {summary['picked']} / {n} | {summary['successes']} / {n} | {fails} |\n")


def run_pick_place(pick_policy: str | Path, place_policy: str | Path, output_dir: str | Path, *, preset: str,
                   episodes: int, first_seed: int = 1000, embodiment: str = "floating", image_size: int = 64,
                   reference: str = "ground_truth", reference_noise: tuple[float, float] = (0.02, 8.0),
                   peg_reference: str | None = None,
                   episode_length: int | None = None, videos: int = 2, device: str = "cpu",
                   progress: bool = True, label: str | None = None) -> dict:
    """Evaluate the chained pipeline; writes ``per_episode.csv``, ``results.md``, ``eval_info.json``
    and ``videos/`` under ``output_dir`` and returns the summary."""
    from lerobot.envs.factory import make_env_pre_post_processors
    from lerobot.utils.io_utils import write_video
    from tqdm import tqdm

    from ..envs.configs import EquiContactEnvConfig
    from ..envs.core import EquiContactEnv
    from ..envs.tasks.pick_place import EPISODE_STEPS

    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    common = {"embodiment": embodiment, "image_size": image_size, "clip_actions": True}
    steps = int(episode_length or EPISODE_STEPS)
    env_cfg = EquiContactEnvConfig(task="pick_place", policy_frame="ee", preset=preset, reference=reference, peg_reference=peg_reference,
                                   reference_position_noise=reference_noise[0], reference_rotation_noise_deg=reference_noise[1],
                                   episode_length=steps, **common)
    stages = [load_stage_policy(pick_policy, 0, common, device, "--pick-policy"),
              load_stage_policy(place_policy, 1, common, device, "--place-policy")]
    policy = ChainedPolicy(stages, int(env_cfg.features["action"].shape[0]), fps=env_cfg.fps)
    env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=stages[1].policy.config)
    kwargs = env_cfg.gym_kwargs
    env = EquiContactEnv(**kwargs)
    rows = []
    try:
        for i in tqdm(range(episodes), desc=f"pick_place {preset}", disable=not progress):
            seed = first_seed + i
            info, frames = run_episode(env, policy, env_pre, env_post, seed, render=i < videos)
            rows.append(episode_row(i, seed, info, policy.transit_steps))
            if progress:
                tqdm.write(f"pick_place {preset} seed {seed}: success {rows[-1]['success']} {rows[-1]['failure_reason']} "
                           f"(switch {rows[-1]['switch_step']}, transit {rows[-1]['transit_steps']}, steps {rows[-1]['steps']})")
            if frames:
                (out / "videos").mkdir(exist_ok=True)
                write_video(out / "videos" / f"eval_episode_{i}.mp4", frames, fps=env_cfg.fps)
    finally:
        env.close()
    with open(out / "per_episode.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
        w.writeheader()
        w.writerows(rows)
    summary = summarize(rows)
    summary.update({"preset": preset, "reference": reference, "peg_reference": peg_reference, "embodiment": embodiment, "first_seed": first_seed,
                    "pick_policy": str(pick_policy), "place_policy": str(place_policy), "episode_length": steps})
    label = label or f"{embodiment}, {preset}, reference {reference}" + (f", peg {peg_reference}" if peg_reference else "")
    (out / "results.md").write_text(report_markdown(summary, label))
    (out / "eval_info.json").write_text(json.dumps({"aggregated": {"pc_success": 100.0 * summary["successes"] / max(1, len(rows)),
                                                                   "n_episodes": len(rows)}, "summary": summary,
                                                    "per_episode": rows}, indent=2))
    return summary

