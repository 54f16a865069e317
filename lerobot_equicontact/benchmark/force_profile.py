"""Force profiles (paper Fig. force-profile comparison): the EE-frame wrench during insertion.

Each method's checkpoint is loaded the way ``lerobot-eval`` loads it (``make_policy`` from the
pretrained config, ``make_pre_post_processors`` from the saved pipelines, the env's own
processors), and LeRobot's ``rollout`` runs it with ``return_observations=True``; the raw
``observation.wrench`` (EE frame, ``[f, m]``, N and N m) of every step is what we plot. Same
seeds for every method.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def rollout_wrenches(ckpt: Path, env_overrides: dict, n_episodes: int, first_seed: int,
                     device: str = "cpu", env_kwargs: dict | None = None, preset: str = "flat_in_dist") -> list[dict]:
    """``n_episodes`` rollouts of checkpoint ``ckpt``; per episode ``{seed, success, wrench (T, 6)}``."""
    import torch
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.factory import make_env, make_env_pre_post_processors
    from lerobot.policies.factory import make_policy, make_pre_post_processors
    from lerobot.scripts.lerobot_eval import rollout

    from ..envs.configs import EquiContactPegInHoleEnvConfig

    env_cfg = EquiContactPegInHoleEnvConfig(preset=preset, **{**(env_kwargs or {}), **env_overrides})
    policy_cfg = PreTrainedConfig.from_pretrained(ckpt)
    policy_cfg.pretrained_path = Path(ckpt)
    policy_cfg.device = device
    policy = make_policy(policy_cfg, env_cfg=env_cfg)
    policy.eval()
    pre, post = make_pre_post_processors(policy_cfg=policy_cfg, pretrained_path=str(ckpt),
                                         preprocessor_overrides={"device_processor": {"device": device}})
    env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=policy_cfg)
    envs = make_env(env_cfg, n_envs=1)
    vec = next(iter(next(iter(envs.values())).values()))
    episodes = []
    try:
        for i in range(n_episodes):
            with torch.no_grad():
                ret = rollout(vec, policy, env_pre, env_post, pre, post, seeds=[first_seed + i], return_observations=True)
            wrench = ret["observation"]["observation.wrench"][0].cpu().numpy()
            done = ret["done"][0].cpu().numpy().astype(bool)
            n = int(np.argmax(done)) + 1 if done.any() else len(done)
            episodes.append({"seed": first_seed + i, "success": bool(ret["success"][0].any()),
                             "wrench": wrench[:n].tolist()})
    finally:
        vec.close()
    return episodes


def force_profiles(methods: dict[str, tuple[str, Path, dict]], n_episodes: int, first_seed: int,
                   device: str = "cpu", env_kwargs: dict | None = None) -> dict[str, Any]:
    """``{key: {name, episodes}}`` for ``methods = {key: (display name, checkpoint, env overrides)}``."""
    from tqdm import tqdm

    out = {}
    for key, (name, ckpt, overrides) in tqdm(methods.items(), desc="force-profile rollouts"):
        out[key] = {"name": name, "episodes": rollout_wrenches(ckpt, overrides, n_episodes, first_seed, device, env_kwargs)}
    return out


def summarize(profile: dict, fps: float = 30.0) -> dict[str, float]:
    """Peak and mean ``|f_z|`` (EE frame) over the steps in contact (``|f| > 1 N``), all episodes."""
    fz_all, peaks = [], []
    for ep in profile["episodes"]:
        w = np.asarray(ep["wrench"], dtype=float).reshape(-1, 6)
        contact = np.linalg.norm(w[:, :3], axis=1) > 1.0
        fz = np.abs(w[contact, 2])
        peaks.append(float(np.abs(w[:, 2]).max()) if len(w) else float("nan"))
        fz_all.extend(fz.tolist())
    return {"peak_fz": float(np.max(peaks)) if peaks else float("nan"),
            "mean_fz_contact": float(np.mean(fz_all)) if fz_all else float("nan"),
            "successes": sum(ep["success"] for ep in profile["episodes"]), "episodes": len(profile["episodes"])}


def plot(profiles: dict[str, Any], path: Path, fps: float = 30.0) -> None:
    """z force (EE frame) vs time, one panel per method, every rollout a line (small PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(profiles)
    fig, axes = plt.subplots(1, max(1, len(keys)), figsize=(3.2 * max(1, len(keys)), 2.6), sharey=True, dpi=80)
    axes = np.atleast_1d(axes)
    for ax, key in zip(axes, keys):
        for ep in profiles[key]["episodes"]:
            w = np.asarray(ep["wrench"], dtype=float).reshape(-1, 6)
            t = np.arange(len(w)) / fps
            ax.plot(t, w[:, 2], lw=1.0, label=f"seed {ep['seed']} ({'ok' if ep['success'] else 'fail'})")
        ax.set_title(profiles[key]["name"], fontsize=9)
        ax.set_xlabel("time (s)", fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=6)
    axes[0].set_ylabel("F_z, EE frame (N)", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
