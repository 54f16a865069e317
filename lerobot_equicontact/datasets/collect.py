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
``prompt_for_episode(i, seed=seed)`` from the paper's prompt list.

The dataset is written into a hidden temporary directory next to ``root`` and moved to ``root``
once finalized. A collection that stops early — SIGINT (Ctrl+C), SIGTERM, ``max_attempts`` used up,
or any error — keeps the episodes saved so far: the writer is finalized, the dataset checked and
moved to ``root`` (nothing is left with no saved episode), and :class:`CollectionStopped` /
:class:`CollectionIncomplete` say how many were kept. Signals only set a flag that the loop reads
between simulation steps, so an episode being saved is always completed; a third signal quits at
once without keeping anything. A lock file next to ``root`` makes a second collection into the same
``root`` fail at once.
"""

from __future__ import annotations

import contextlib
import fcntl
import logging
import math
import numbers
import os
import shutil
import signal
import threading
import uuid
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UserError
from ..prompts import prompt_for_episode
from . import schema
from .record import WorldDatasetWriter

#: DART execution noise of ``collect`` (position std in m, rotation std in deg per axis); measured
#: on the benchmark's budget: G-CompACT 1/5 -> 3/5 on unseen platform poses (docs/policy.md, "Diagnosis").
DEFAULT_EXECUTION_NOISE: tuple[float, float] = (0.0008, 1.5)

#: The env's image sizes (``PegInHoleEnv``).
IMAGE_SIZE_RANGE: tuple[int, int] = (16, 640)

logger = logging.getLogger(__name__)

_DOCS = "docs/datasets.md, 'Interrupted or failed collection'"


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


class CollectionStopped(KeyboardInterrupt):
    """SIGINT or SIGTERM stopped ``collect``; ``kept`` finished episodes are a dataset at ``root``
    (``root`` is ``None`` when none was kept). ``exit_status`` is the shell's ``128 + signal``."""

    def __init__(self, signum: int, kept: int, episodes: int, root: Path | None, seed: int, note: str = "") -> None:
        self.signum, self.kept, self.episodes, self.root = signum, kept, episodes, root
        self.exit_status = 128 + signum
        name = signal.Signals(signum).name
        super().__init__(f"collect stopped by {name} after {kept} of {episodes} episodes; "
                         f"{_kept_phrase(kept, episodes, root, seed)}{note}")


class CollectionIncomplete(UserError):
    """``max_attempts`` ran out before ``episodes`` successes; ``kept`` episodes are a dataset at ``root``."""

    def __init__(self, message: str, kept: int, root: Path | None) -> None:
        self.kept, self.root = kept, root
        super().__init__(message)


def _kept_phrase(kept: int, episodes: int, root: Path | None, seed: int) -> str:
    if root is None:
        return "nothing was kept (no dataset, no temporary folder)."
    rest = episodes - kept
    more = (f"; to add the other {rest}, collect them with another --seed (e.g. --seed {seed + 1}) into a new --root "
            f"and merge the two with `lerobot-edit-dataset --operation.type merge` ({_DOCS})") if rest > 0 else ""
    return f"kept the {kept} finished episode{'s' if kept != 1 else ''} as a dataset at {root}{more}."


class _StopRequests:
    """SIGINT/SIGTERM -> a flag the collection loop reads between simulation steps (main thread only).

    The first request stops the collection at the next step (an episode being saved is completed);
    a third one restores the default action and quits at once.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self._count = 0
        self._previous: dict[int, object] = {}

    def __enter__(self) -> _StopRequests:
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._previous[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():  # None: a handler not set from Python
            signal.signal(s, signal.SIG_DFL if handler is None else handler)

    def _handle(self, signum: int, frame) -> None:
        self._count += 1
        if self.signum is None:
            self.signum = signum
        if self._count >= 3:
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)


class _Stop(Exception):
    """Internal: a stop request was seen between steps."""


@contextlib.contextmanager
def _exclusive(root: Path):
    """Hold ``.<root>.collect.lock`` next to ``root`` (fcntl lock; removed on exit)."""
    lock = root.parent / f".{root.name}.collect.lock"
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as e:
            raise UserError(f"--root {root}: cannot create the lock file {lock} ({e.strerror}); choose a writable --root.") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise UserError(f"--root {root}: another `collect` is writing this dataset right now (it holds {lock}); "
                            "wait for it to finish, or choose another --root.") from None
        try:  # the holder before us may have removed the file between our open and our lock
            current = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            break
        os.close(fd)
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)
        os.close(fd)


def _refuse_existing(root: Path) -> None:
    if root.exists() or root.is_symlink():
        raise UserError(f"--root {root}: already exists; collect writes a new dataset: choose a new --root, or remove "
                        f"the old folder first (to add episodes to it, collect into a new --root and merge, {_DOCS}).")


def _check_arguments(episodes, image_size, max_attempts, max_episode_steps, execution_noise, preset, embodiment, task) -> None:
    from ..envs.presets import PRESETS

    def positive_int(name: str, value, low: int = 1, high: int | None = None) -> None:
        ok = isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= low and (high is None or value <= high)
        if not ok:
            want = f"an integer in {low}..{high}" if high is not None else f"an integer >= {low}"
            raise UserError(f"{name}: expected {want}, got {value!r}.")

    positive_int("episodes (--episodes)", episodes)
    positive_int("image_size (--image-size)", image_size, *IMAGE_SIZE_RANGE)
    positive_int("max_episode_steps (--max-episode-steps)", max_episode_steps)
    if max_attempts is not None:
        positive_int("max_attempts (--max-attempts)", max_attempts)
    noise = tuple(execution_noise)
    if len(noise) != 2 or not all(isinstance(v, numbers.Real) and math.isfinite(v) and v >= 0 for v in noise):
        raise UserError(f"execution_noise: expected (position std in m, rotation std in deg), both finite and >= 0, got {noise!r}.")
    if preset not in PRESETS:
        raise UserError(f"preset (--preset): unknown {preset!r}; choose one of {', '.join(sorted(PRESETS))}.")
    from ..envs.tasks import check_task_name
    from ..envs.validation import EMBODIMENTS, check_choice

    check_choice(embodiment, "embodiment (--embodiment)", EMBODIMENTS)
    check_task_name(task, "task (--task)")


def _check_dataset(root: Path, kept: int) -> None:
    """The finalized dataset at ``root`` has ``kept`` episodes and readable data files (no Hub access)."""
    import pyarrow.parquet as pq
    from lerobot.datasets.io_utils import load_episodes, load_info

    info = load_info(root)
    episodes = load_episodes(root)
    rows = sum(pq.read_metadata(p).num_rows for p in (root / "data").rglob("*.parquet"))
    if not (info.total_episodes == len(episodes) == kept and rows == info.total_frames):
        raise RuntimeError(f"dataset at {root}: {info.total_episodes} episodes in info.json, {len(episodes)} in "
                           f"meta/episodes, {rows} data rows for {info.total_frames} frames; expected {kept} episodes.")


def _move_into_place(tmp: Path, root: Path) -> Path:
    """Rename the finished dataset ``tmp`` to ``root``; should ``root`` have appeared meanwhile (written by
    something else than ``collect``), to a visible folder beside it instead. Returns where it went."""
    if root.exists() or root.is_symlink():
        other = root.with_name(f"{root.name}.collected-{tmp.name.rsplit('-', 1)[-1]}")
        tmp.rename(other)
        logger.warning("collect: %s appeared while collecting; the dataset is at %s instead", root, other)
        return other
    tmp.rename(root)
    return root


def _keep_partial(writer: WorldDatasetWriter | None, tmp: Path, root: Path) -> Path | None:
    """After an early stop: finalize the writer, and move the saved episodes into place if there are any
    and they form a valid dataset; otherwise remove ``tmp``. Returns where they are, or ``None``; never raises."""
    kept = writer.num_episodes if writer is not None else 0
    try:
        if writer is not None:
            writer.discard_episode()  # the unfinished episode's frames and images
            writer.finalize()  # closes LeRobot's parquet writers (left open, pyarrow aborts at exit)
        if kept >= 1:
            _check_dataset(tmp, kept)
            return _move_into_place(tmp, root)
    except BaseException as e:  # noqa: BLE001 - the caller re-raises what stopped the collection
        logger.error("collect: could not keep the %d saved episodes: %s", kept, e)
    shutil.rmtree(tmp, ignore_errors=True)
    return None


def collect_demonstrations(
    repo_id: str,
    root: str | Path,
    episodes: int,
    preset: str = "flat_in_dist",
    embodiment: str = "arm",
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
    variant: str | None = None,
    lighting: str = "world",
    randomize_background: bool = False,
    platform_surface: bool = False,
    task_labels: bool = False,
) -> CollectionResult:
    """Record ``episodes`` successful expert demonstrations into the new dataset ``root``.

    ``max_attempts`` defaults to ``2 * episodes + 5``; when it runs out, :class:`CollectionIncomplete`
    (a :class:`~lerobot_equicontact.errors.UserError`) is raised. SIGINT/SIGTERM raise
    :class:`CollectionStopped` (a ``KeyboardInterrupt``). Either way, and after any other error, the
    episodes saved so far are kept as a finalized dataset at ``root`` (nothing is written when there
    are none), and nothing is pushed. ``root`` must not exist yet, and no other collection may be
    writing it. ``task="pick"``: the pick task with :class:`~lerobot_equicontact.envs.ScriptedPickExpert`;
    the action gets the gripper command as a 16th column named ``gripper.cmd`` and the episodes' task
    strings come from the paper's picking prompts. ``lighting``: the env's (``envs.scene.LIGHTINGS``; evaluate
    with the same ``--env.lighting``). ``randomize_background``: a random table colour per episode (the
    env's; evaluate without it). ``platform_surface``: a plate around the board that moves with it (the
    env's; evaluate with the same ``--env.platform_surface``). ``task_labels``: also record the task's
    privileged training labels (``Task.label_dims``, e.g. wiping's ``observation.marker_line``; an error
    for a task without any). ``variant`` is the deprecated name of
    ``embodiment``.
    """
    if variant is not None:
        import warnings

        warnings.warn("collect_demonstrations(variant=...) is deprecated; use embodiment=...", DeprecationWarning, stacklevel=2)
        embodiment = variant
    _check_arguments(episodes, image_size, max_attempts, max_episode_steps, execution_noise, preset, embodiment, task)
    from ..envs.scene import LIGHTINGS
    from ..envs.validation import check_choice

    check_choice(lighting, "lighting (--lighting)", LIGHTINGS)
    if task_labels:
        from ..envs.tasks import get_task_class

        if not get_task_class(task).label_dims:
            raise UserError(f"--task-labels: the {task!r} task has no training labels (Task.label_dims); drop the flag.")
    root = Path(root)
    _refuse_existing(root)
    made = [p for p in (root.parent, *root.parent.parents) if not p.exists()]
    try:
        root.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"--root {root}: cannot create its parent folder ({e.strerror}); choose a writable --root.") from None
    stop = _StopRequests()
    try:
        with _exclusive(root), stop:
            _refuse_existing(root)  # a collection that held the lock before us may have finished
            for stale in root.parent.iterdir():  # left by a collection killed with SIGKILL
                if stale.name.startswith(f".{root.name}.partial-") and stale.is_dir():
                    logger.warning("collect: removing %s, left by an earlier collection that was killed", stale)
                    shutil.rmtree(stale, ignore_errors=True)
            result = _collect(repo_id, root, episodes, preset, embodiment, image_size, seed, cameras, reference,
                              max_episode_steps, max_attempts, progress, task, execution_noise, stop, lighting,
                              randomize_background, platform_surface, task_labels)
    except BaseException:
        if not root.exists():
            for p in made:  # parent folders this call created, now empty
                with contextlib.suppress(OSError):
                    p.rmdir()
        raise

    root = result.root
    if push_to_hub:  # LeRobot's push_to_hub with the project's card (frame conventions, units)
        if stop.signum is not None:  # asked to stop while the last episode was being saved: complete, not pushed
            raise CollectionStopped(stop.signum, episodes, episodes, root, seed, " It was not pushed to the Hub.")
        from .hub import push_dataset

        try:
            push_dataset(root, repo_id, private=private, reference_source=reference)
        except KeyboardInterrupt:
            raise CollectionStopped(signal.SIGINT, episodes, episodes, root, seed,
                                    " The push to the Hub was interrupted; push it again with "
                                    "`LeRobotDataset(repo_id, root=root).push_to_hub()`.") from None
    logger.info("collect: %d episodes (%d frames) in %d attempts, %d failed %s", episodes, result.frames,
                result.attempts, result.failed, dict(result.failures))
    return result


def _collect(repo_id, root, episodes, preset, embodiment, image_size, seed, cameras, reference, max_episode_steps,
             max_attempts, progress, task, execution_noise, stop: _StopRequests, lighting: str = "world",
             randomize_background: bool = False, platform_surface: bool = False, task_labels: bool = False) -> CollectionResult:
    from tqdm import tqdm

    from ..envs import EquiContactEnv
    from ..envs.execution_noise import ExecutionNoise

    noise = ExecutionNoise(position_std=execution_noise[0], rotation_std_deg=execution_noise[1])
    max_attempts = int(max_attempts) if max_attempts is not None else 2 * episodes + 5
    env = EquiContactEnv(
        embodiment=embodiment,
        controller="gac",
        image_size=image_size,
        cameras=cameras,
        preset=preset,
        reference=reference,
        max_episode_steps=max_episode_steps,
        render_mode=None,
        task=task,
        lighting=lighting,
        randomize_background=bool(randomize_background),
        platform_surface=bool(platform_surface),
    )
    expert = env.task_impl.make_expert(env, seed=seed)
    columns = tuple(name for name, *_ in env.task_impl.action_columns)
    extra = {"extra_action_names": columns} if columns else {}
    if task_labels:
        extra["label_dims"] = env.task_impl.label_dims
    tmp = root.parent / f".{root.name}.partial-{uuid.uuid4().hex[:8]}"
    failures: Counter = Counter()
    frames = attempts = 0
    writer = bar = None
    try:
        writer = WorldDatasetWriter(repo_id, tmp, cameras=cameras, image_size=image_size, robot_type=f"equicontact_pih_{embodiment}", **extra)
        bar = tqdm(total=episodes, desc=f"Collecting expert demonstrations ({preset}, {embodiment})", unit="episode", disable=not progress)
        while writer.num_episodes < episodes:
            if stop.signum is not None:
                raise _Stop
            if attempts >= max_attempts:
                raise CollectionIncomplete(
                    f"--max-attempts: only {writer.num_episodes} of {episodes} expert episodes succeeded in {attempts} "
                    f"attempt{'s' if attempts != 1 else ''} (failures: {dict(failures)}); raise --max-attempts or check --preset/--embodiment", 0, None)
            episode_seed = seed * 100_003 + attempts
            attempts += 1
            obs, info = env.reset(seed=episode_seed, options={"preset": preset})
            expert.reset(seed=episode_seed)
            noise.reset(seed=episode_seed)
            prompt = prompt_for_episode(writer.num_episodes, env.task_impl.prompt_set, seed=seed)
            n = 0
            while True:
                action = expert.act(obs)
                writer.add_frame(obs["agent_pos"], obs["wrench"], obs["reference_pose"], action, obs.get("pixels", {}), prompt,
                                 env.task_impl.labels() if task_labels else None)
                n += 1
                # DART: the env executes a perturbed command, the dataset keeps the expert's label
                obs, _, terminated, truncated, info = env.step(noise.perturb(action))
                if stop.signum is not None:
                    raise _Stop
                if terminated or truncated:
                    break
            if info.get("is_success"):
                writer.save_episode(parallel_encoding=False)  # in this process: no encoder processes to interrupt
                frames += n
                bar.update(1)
            else:
                writer.discard_episode()
                failures[info.get("failure_reason") or "unknown"] += 1
                bar.set_postfix(failed=sum(failures.values()))
        bar.close()
        writer.finalize()
        root = _move_into_place(tmp, root)
    except BaseException as exc:
        if bar is not None:
            bar.close()
        kept_root = _keep_partial(writer, tmp, root)
        kept = writer.num_episodes if writer is not None and kept_root is not None else 0
        if isinstance(exc, _Stop):
            raise CollectionStopped(stop.signum, kept, episodes, kept_root, seed) from None
        if isinstance(exc, CollectionIncomplete):
            raise CollectionIncomplete(f"{exc}; {_kept_phrase(kept, episodes, kept_root, seed)}", kept, kept_root) from None
        if kept_root is not None:
            exc.add_note(f"collect: {_kept_phrase(kept, episodes, kept_root, seed)}")
        raise
    finally:
        env.close()
    return CollectionResult(root, repo_id, episodes, frames, attempts, failures)
