"""Scripted-expert demonstrations in the simulator -> world-frame LeRobotDataset (``collect``).

Each attempt resets :class:`~lerobot_equicontact.envs.PegInHoleEnv` (seeded, the preset's
platform pose, randomised start pose), runs :class:`~lerobot_equicontact.envs.ScriptedExpert` and
records, per 30 Hz step ``t``, the observation ``o_t`` together with the action the expert
commanded at ``o_t``: ``observation.state`` (24) = ``[agent_pos (world EE pose), wrench,
reference_pose]``, the wrist cameras, ``action`` = desired world pose + 6 gains — the features
``lerobot-record`` writes on ``--robot.type=equicontact_sim`` (:func:`.record.world_features`).
The env executes the expert's command perturbed by :class:`~lerobot_equicontact.envs.execution_noise.ExecutionNoise`
(DART; ``execution_noise`` = (position std in m, rotation std in deg), default
:data:`DEFAULT_EXECUTION_NOISE`) while the dataset stores the clean command, so the data shows the
expert correcting errors (what a policy with relative actions needs). Only successful episodes are kept; the task string of the ``i``-th kept episode is
``prompt_for_episode(i, seed=seed)`` from the paper's prompt list. The dataset is written into a
hidden temporary directory and moved to ``root`` only once finalized.
"""

from __future__ import annotations

import logging
import shutil
import uuid
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ..prompts import prompt_for_episode
from . import schema
from .record import WorldDatasetWriter

#: DART execution noise of ``collect`` (position std in m, rotation std in deg per axis); measured
#: on the benchmark's budget: G-CompACT 1/5 -> 3/5 on unseen platform poses (docs/policy.md, "Diagnosis").
DEFAULT_EXECUTION_NOISE: tuple[float, float] = (0.0008, 1.5)

logger = logging.getLogger(__name__)


@dataclass
class CollectionResult:
    root: Path
    repo_id: str
    episodes: int
    frames: int
    attempts: int
    failures: Counter = field(default_factory=Counter)

    @property
    def failed(self) -> int:
        return sum(self.failures.values())


def collect_demonstrations(
    repo_id: str,
    root: str | Path,
    episodes: int,
    preset: str = "flat_in_dist",
    variant: str = "arm",
    image_size: int = 128,
    seed: int = 0,
    cameras: tuple[str, ...] = schema.WRIST_CAMERAS,
    reference: str = "ground_truth",
    max_episode_steps: int = 300,
    max_attempts: int | None = None,
    push_to_hub: bool = False,
    private: bool = False,
    progress: bool = True,
    task: str = "insert",
    execution_noise: tuple[float, float] = DEFAULT_EXECUTION_NOISE,
) -> CollectionResult:
    """Record ``episodes`` successful expert demonstrations; raise if ``max_attempts`` run out.

    ``max_attempts`` defaults to ``2 * episodes + 5``. ``root`` must not exist yet.
    ``task="pick"``: the pick task with :class:`~lerobot_equicontact.envs.ScriptedPickExpert`; the
    action gets the gripper command as a 16th column named ``gripper.cmd`` and the episodes' task
    strings come from the paper's picking prompts.
    """
    from tqdm import tqdm

    from ..envs import PegInHoleEnv, ScriptedExpert, ScriptedPickExpert
    from ..teleop.action_keys import GRIPPER_KEY

    if task not in ("insert", "pick"):
        raise ValueError(f"task: expected 'insert' or 'pick', got {task!r}.")

    if episodes < 1:
        raise ValueError(f"episodes: expected >= 1, got {episodes}.")
    root = Path(root)
    if root.exists():
        raise FileExistsError(f"root {root} already exists; choose a new --root (LeRobot writes a fresh dataset).")
    from ..envs.execution_noise import ExecutionNoise

    noise = ExecutionNoise(position_std=execution_noise[0], rotation_std_deg=execution_noise[1])
    max_attempts = int(max_attempts) if max_attempts is not None else 2 * episodes + 5
    env = PegInHoleEnv(
        variant=variant,
        controller="gac",
        image_size=image_size,
        cameras=cameras,
        preset=preset,
        reference=reference,
        max_episode_steps=max_episode_steps,
        render_mode=None,
        task=task,
    )
    expert = ScriptedExpert(env, seed=seed) if task == "insert" else ScriptedPickExpert(env, seed=seed)
    extra = {"extra_action_names": (GRIPPER_KEY,)} if task == "pick" else {}
    root.parent.mkdir(parents=True, exist_ok=True)
    tmp = root.parent / f".{root.name}.partial-{uuid.uuid4().hex[:8]}"
    failures: Counter = Counter()
    frames = attempts = 0
    try:
        writer = WorldDatasetWriter(repo_id, tmp, cameras=cameras, image_size=image_size, robot_type=f"equicontact_pih_{variant}", **extra)
        bar = tqdm(total=episodes, desc=f"Collecting expert demonstrations ({preset}, {variant})", unit="episode", disable=not progress)
        while writer.num_episodes < episodes:
            if attempts >= max_attempts:
                raise RuntimeError(
                    f"collect: only {writer.num_episodes}/{episodes} successful expert episodes after {attempts} "
                    f"attempts (failures: {dict(failures)}); check the preset/variant or raise max_attempts."
                )
            episode_seed = seed * 100_003 + attempts
            attempts += 1
            obs, info = env.reset(seed=episode_seed, options={"preset": preset})
            expert.reset(seed=episode_seed)
            noise.reset(seed=episode_seed)
            prompt = prompt_for_episode(writer.num_episodes, "pih_pick" if task == "pick" else "pih_place", seed=seed)
            n = 0
            while True:
                action = expert.act(obs)
                writer.add_frame(obs["agent_pos"], obs["wrench"], obs["reference_pose"], action, obs.get("pixels", {}), prompt)
                n += 1
                # DART: the env executes a perturbed command, the dataset keeps the expert's label
                obs, _, terminated, truncated, info = env.step(noise.perturb(action))
                if terminated or truncated:
                    break
            if info.get("is_success"):
                writer.save_episode()
                frames += n
                bar.update(1)
            else:
                writer.discard_episode()
                failures[info.get("failure_reason") or "unknown"] += 1
                bar.set_postfix(failed=sum(failures.values()))
        bar.close()
        writer.finalize()
        tmp.rename(root)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        env.close()

    if push_to_hub:  # LeRobot's push_to_hub with the project's card (frame conventions, units)
        from .hub import push_dataset

        push_dataset(root, repo_id, private=private, reference_source=reference)
    result = CollectionResult(root, repo_id, episodes, frames, attempts, failures)
    logger.info("collect: %d episodes (%d frames) in %d attempts, %d failed %s", episodes, frames, attempts, result.failed, dict(failures))
    return result
