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
                     device: str = "cpu", env_kwargs: dict | None = None, preset: str = "flat_in_dist",
                     policy_overrides: dict | None = None) -> list[dict]:
    """``n_episodes`` rollouts of checkpoint ``ckpt``; per episode ``{seed, success, wrench (T, 6)}``.
    ``policy_overrides``: fields of the saved policy config to change, as ``lerobot-eval --policy.<field>=``."""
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
    for k, v in (policy_overrides or {}).items():
        setattr(policy_cfg, k, v)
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
    """``{key: {name, episodes}}`` for ``methods = {key: (display name, checkpoint, env overrides[,
    policy overrides])}``."""
    from tqdm import tqdm

    out = {}
    for key, (name, ckpt, overrides, *policy) in tqdm(methods.items(), desc="force-profile rollouts"):
        out[key] = {"name": name, "episodes": rollout_wrenches(ckpt, overrides, n_episodes, first_seed, device, env_kwargs,
                                                               policy_overrides=policy[0] if policy else None)}
    return out


#: A step is "in contact" when the F/T force exceeds this (N) ...
CONTACT_FORCE = 1.0
#: ... after the first this many seconds: the tool's inertial load on the F/T when the first command
#: accelerates it (0.1 s) is not contact.
START_TRANSIENT_S = 0.2
#: Points of the normalised contact time [0, 1] the profiles are resampled to.
PROFILE_BINS = 50


def contact_window(wrench: np.ndarray, fps: float = 30.0) -> tuple[int, int] | None:
    """``(first, end)`` steps of an episode's contact phase: from the first step after
    ``START_TRANSIENT_S`` with ``|f| > CONTACT_FORCE`` to the end of the episode (insertion: the
    peg touches the board or the chamfer, then searches, enters and seats; wiping: the press and the
    wipe); ``None`` without contact."""
    f = np.linalg.norm(wrench[:, :3], axis=1)
    skip = int(round(START_TRANSIENT_S * fps))
    hits = np.flatnonzero(f[skip:] > CONTACT_FORCE)
    return None if not len(hits) else (skip + int(hits[0]), len(wrench))


def normalized_profiles(profile: dict, bins: int = PROFILE_BINS, fps: float = 30.0) -> dict[str, np.ndarray]:
    """Every episode's ``F_z`` and torque magnitude ``|m|`` (EE frame) over its contact window,
    resampled (linear interpolation) to ``bins`` points of normalised contact time ``s`` in [0, 1]:
    ``{"s": (bins,), "fz": (n, bins), "m": (n, bins)}`` for the ``n`` episodes with contact."""
    s = np.linspace(0.0, 1.0, bins)
    fz, m = [], []
    for ep in profile["episodes"]:
        w = np.asarray(ep["wrench"], dtype=float).reshape(-1, 6)
        win = contact_window(w, fps)
        if win is None or win[1] - win[0] < 2:
            continue
        seg = w[win[0]:win[1]]
        u = np.linspace(0.0, 1.0, len(seg))
        fz.append(np.interp(s, u, seg[:, 2]))
        m.append(np.interp(s, u, np.linalg.norm(seg[:, 3:], axis=1)))
    return {"s": s, "fz": np.array(fz).reshape(-1, bins), "m": np.array(m).reshape(-1, bins)}


def summarize(profile: dict, fps: float = 30.0) -> dict[str, float]:
    """Per episode, over its contact window (:func:`contact_window`): peak ``|F_z|``, mean ``|F_z|``
    and peak ``|m|``; returned as the mean and the standard deviation over the episodes with contact
    (``*_mean``, ``*_std``), with the successes and counts."""
    per = {"peak_fz": [], "mean_fz": [], "peak_m": []}
    for ep in profile["episodes"]:
        w = np.asarray(ep["wrench"], dtype=float).reshape(-1, 6)
        win = contact_window(w, fps)
        if win is None:
            continue
        seg = w[win[0]:win[1]]
        per["peak_fz"].append(float(np.abs(seg[:, 2]).max()))
        per["mean_fz"].append(float(np.abs(seg[:, 2]).mean()))
        per["peak_m"].append(float(np.linalg.norm(seg[:, 3:], axis=1).max()))
    out: dict[str, float] = {"successes": sum(ep["success"] for ep in profile["episodes"]),
                             "episodes": len(profile["episodes"]), "in_contact": len(per["peak_fz"])}
    for k, v in per.items():
        out[f"{k}_mean"] = float(np.mean(v)) if v else float("nan")
        out[f"{k}_std"] = float(np.std(v)) if v else float("nan")
    return out


def plot(profiles: dict[str, Any], path: Path, fps: float = 30.0) -> None:
    """Mean (line) and spread (band: +-1 standard deviation over the episodes) of ``F_z`` and of the
    torque magnitude ``|m|`` (EE frame) over normalised contact time, one colour per method (the
    paper's force-profile figure), small PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(7.5, 2.8), dpi=80)
    for key in profiles:
        prof = normalized_profiles(profiles[key], fps=fps)
        n = len(prof["fz"])
        for ax, name in zip(axes, ("fz", "m")):
            if not n:
                continue
            mean, std = prof[name].mean(0), prof[name].std(0)
            (line,) = ax.plot(prof["s"], mean, lw=1.3, label=f"{profiles[key]['name']} (n={n})")
            ax.fill_between(prof["s"], mean - std, mean + std, color=line.get_color(), alpha=0.2, lw=0)
    for ax, label in zip(axes, ("F_z, EE frame (N)", "|m|, EE frame (N m)")):
        ax.set_xlabel("normalised contact time", fontsize=8)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=6)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
