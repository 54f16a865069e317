"""The benchmark's stages, scheduled and executed: the protocol of :mod:`.protocol`, run.

1. ``collect`` scripted-expert demonstrations on the fixed flat platform only (start poses
   randomized): ONE world-frame dataset per task (insertion; screwing and wiping for the "tasks"
   table) feeds every method of that task;
2. dataset views: ``convert --target ee`` (EquiContact), ``--target world_pose`` (ACT: world pose in,
   world pose out) and ``--target world_pose_wrench`` (CompACT: world pose + F/T in, world pose +
   gains out);
3. ``lerobot-train`` each policy with the same steps, batch, seed and transformer sizes: LeRobot's
   own ``act`` for the baselines, ``gcompact`` for EquiContact;
4. ``lerobot-eval`` every row with the same evaluation seeds (episode ``i`` of every row uses env
   seed ``eval_seed + i``); the Diff-EDF rows first train their estimator with ``train-edf``;
5. force profiles: a few in-process rollouts per method (:mod:`.force_profile`);
6. the report (:mod:`.report`).

Every stage but the view conversions and the force profiles is a subprocess running the printed
command (:mod:`.stages`). Stages whose outputs exist are skipped (an interrupted run resumes);
``force=True`` redoes them. Heavy modules (torch, lerobot) are imported inside the stages only.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..datasets import schema
from ..datasets.completeness import has_episodes
from ..threads import stage_threads, thread_env
from .stages import base_env, bin_path, format_command, gcompact_backend, read_episodes, run_timed
from .protocol import (BUDGETS, DEFAULT_BUDGET, DIFFEDF_ROWS, FORCE_ROWS, PAPER_EDF_SCENES, METHODS, TASK_DATA,
                       TEMPORAL_ENSEMBLE_COEFF, Budget, Method, Row, select_rows)

#: Where data, checkpoints, evaluation outputs, logs and ``timings.json`` go (``--output-dir``).
DEFAULT_OUTPUT_DIR = Path("outputs/benchmark")
#: Where the generated paper outputs go (``--results-dir``): ``per_episode.csv``,
#: ``force_profile.csv``, ``force_profile.png`` and, unless ``report`` says otherwise, the report.
#: The repository keeps the published run's outputs there (``results/``, read by docs/results.md).
DEFAULT_RESULTS_DIR = Path("results")
#: The markdown report's file name inside the results directory (``--report`` overrides the path).
REPORT_NAME = "results.md"


@dataclass
class Plan:
    out: Path
    budget_name: str
    budget: Budget
    episodes: int
    train_steps: int
    batch_size: int
    eval_episodes: int
    force_episodes: int
    rows: list[Row]
    device: str
    seed: int
    eval_seed: int
    log: Path
    jobs: int = 1
    #: the budget's per-task recipe changes less the ones given explicitly (``Budget.task_recipes``)
    task_recipes: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    #: a :class:`.preload.Forks` that runs the console-script stages, or None (subprocesses)
    forks: object = None
    commands: list[list[str]] = field(default_factory=list)  # argv of every stage; the report prints them portably

    def recipe(self, task: str) -> dict:
        """``{"episodes", "train_steps", "lighting", "temporal_ensemble_coeff", "randomize_background",
        "platform_surface", "aux_line_weight"}`` of the methods trained on ``task``'s demonstrations."""
        base = {"episodes": self.episodes, "train_steps": self.train_steps, "lighting": self.budget.lighting,
                "temporal_ensemble_coeff": TEMPORAL_ENSEMBLE_COEFF, "randomize_background": False,
                "platform_surface": False, "aux_line_weight": 0.0}
        return {**base, **self.task_recipes.get(task, {})}


def task_recipes(budget: Budget, **given) -> dict:
    """``budget.task_recipes`` less the settings given explicitly (``given``: the ``--episodes``,
    ``--train-steps`` and ``--lighting`` overrides, None where not given): an explicit flag applies to
    every task."""
    return {t: {k: v for k, v in r.items() if given.get(k) is None} for t, r in budget.task_recipes.items()}


def run_benchmark(output_dir: Path = DEFAULT_OUTPUT_DIR, budget: str = DEFAULT_BUDGET, *,
                  episodes: int | None = None, train_steps: int | None = None, batch_size: int | None = None,
                  eval_episodes: int | None = None, force_episodes: int | None = None,
                  rows: list[str] | None = None, tables: list[str] | None = None, results_dir: Path | None = None, report: Path | None = None,
                  device: str = "cpu", seed: int = 0, eval_seed: int = 1000, jobs: int = 2,
                  force_profile: bool = True, force: bool = False, embodiment: str | None = None,
                  lighting: str | None = None, image_size: int | None = None, preload: bool = True) -> Path:
    """Run every stage of the benchmark (resuming from the outputs that exist) and write the report.

    ``None`` overrides take the budget's value; ``rows`` are ``key:scenario`` ids (when None: the rows
    of ``tables``, else of the budget's tables; an unknown id is a :class:`~lerobot_equicontact.errors.UserError`). ``results_dir``
    defaults to :data:`DEFAULT_RESULTS_DIR`, ``report`` to ``<results_dir>/results.md``. ``preload``:
    run the console-script stages as forks of one process that imported LeRobot once
    (:mod:`.preload`) instead of as fresh subprocesses. Returns the report's path.
    """
    b = BUDGETS[budget]
    if embodiment is not None and embodiment != b.embodiment:  # e.g. the small recipe's rows on the arm
        b = replace(b, embodiment=embodiment)
    if lighting is not None and lighting != b.lighting:  # e.g. a light that moves with the wrist cameras
        b = replace(b, lighting=lighting)
    if image_size is not None and image_size != b.image_size:  # e.g. the paper's 128x128 wrist images
        b = replace(b, image_size=image_size)
    out = Path(output_dir).resolve()
    results_dir = Path(DEFAULT_RESULTS_DIR if results_dir is None else results_dir).resolve()
    report = Path(results_dir / REPORT_NAME if report is None else report).resolve()
    plan = Plan(
        out=out, budget_name=budget, budget=b,
        episodes=episodes or b.episodes, train_steps=train_steps or b.train_steps,
        batch_size=batch_size or b.batch_size, eval_episodes=eval_episodes or b.eval_episodes,
        force_episodes=b.force_episodes if force_episodes is None else force_episodes,
        rows=select_rows(rows, b, tables), device=device, seed=seed, eval_seed=eval_seed,
        log=out / "logs", jobs=max(1, jobs),
        task_recipes=task_recipes(b, episodes=episodes, train_steps=train_steps, lighting=lighting),
    )
    if force:
        for d in ("data", "train", "eval", "force_profile", "timings.json"):
            p = out / d
            shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    timings_path = out / "timings.json"
    plan.timings = json.loads(timings_path.read_text()) if timings_path.exists() else {}
    t0 = time.perf_counter()
    if preload:
        plan.forks = start_forks(plan)

    def save_timings():
        server_cpu = plan.forks.server_cpu_s() if plan.forks is not None else None
        if server_cpu is not None:  # its imports overlap the stages: CPU only
            plan.timings["preload (fork server)"] = {"wall_s": 0.0, "cpu_s": round(server_cpu, 1)}
        timings_path.write_text(json.dumps(plan.timings, indent=2))

    methods = sorted({r.method for r in plan.rows})
    methods = sorted(set(methods) | set(trained_methods(methods)))
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=plan.jobs) as pool:
        # One collect per task, then Diff-EDF and the wrist localizer, which render their own scenes and
        # so run beside the demonstrations instead of after them.
        tasks = sorted({METHODS[m].task for m in methods}, key=list(TASK_DATA).index)
        plan.commands += [collect_cmd(plan, task) for task in tasks]
        collects = {task: pool.submit(collect, plan, task) for task in tasks}
        independent = start_independent(plan, methods, pool)
        worlds = {task: f.result() for task, f in collects.items()}
        save_timings()
        targets = {(task, t): view(plan, worlds[task], t, task)
                   for task, t in sorted({(METHODS[m].task, METHODS[m].view) for m in methods}, key=lambda k: (list(TASK_DATA).index(k[0]), k[1]))}
        views = {m: targets[(METHODS[m].task, METHODS[m].view)] for m in methods}
        save_timings()
        ckpts, eval_dirs = train_and_evaluate(plan, methods, views, pool, independent)
    plan.commands += [train_cmd(plan, METHODS[m], views[m], plan.out / "train" / m) for m in trained_methods(methods)]
    plan.commands += [train_edf_cmd(plan, kind) for kind in edf_kinds(plan)]
    for m in methods:
        if METHODS[m].localizer_of:
            plan.commands += [train_localizer_cmd(plan), attach_cmd(plan, METHODS[m])]
    save_timings()

    from .report import EvalResult, write_outputs

    plan.commands += [eval_cmd(plan, r, ckpts[r.method], plan.out / "eval" / f"{r.key}__{r.scenario}") for r in plan.rows]
    results = [EvalResult(row=r, episodes=read_episodes(d), first_seed=plan.eval_seed) for r, d in zip(plan.rows, eval_dirs)]

    profiles = {}
    if force_profile and plan.force_episodes > 0:
        from .force_profile import force_profiles

        wanted = {k: v for k, v in FORCE_ROWS.items() if v[1] in ckpts}
        t, c = time.perf_counter(), time.process_time()
        cached = out / "force_profile" / "profiles.json"
        fp_stamp = {"checkpoints": {k: _checkpoint_version(ckpts[m]) for k, (_, m, _) in sorted(wanted.items())}}
        if not _kept(cached.parent, cached, fp_stamp):
            cmd_note = f"in-process rollouts ({plan.force_episodes} per method, seeds {plan.eval_seed}..)"
            print(f"\nForce profiles: {cmd_note}", flush=True)
            profiles = force_profiles(
                {k: (name, ckpts[m], {"lighting": plan.recipe(METHODS[m].task)["lighting"],
                                      "platform_surface": plan.recipe(METHODS[m].task)["platform_surface"], **env_overrides},
                     {"temporal_ensemble_coeff": plan.recipe(METHODS[m].task)["temporal_ensemble_coeff"]})
                 for k, (name, m, env_overrides) in wanted.items()},
                n_episodes=plan.force_episodes, first_seed=plan.eval_seed, device=plan.device,
                env_kwargs=env_kwargs(plan),
            )
            cached.parent.mkdir(parents=True, exist_ok=True)
            cached.write_text(json.dumps(profiles))
            _write_stamp(cached.parent, fp_stamp)
            plan.timings["force_profile"] = {"wall_s": round(time.perf_counter() - t, 1),
                                             "cpu_s": round(time.process_time() - c, 1)}
            save_timings()
        profiles = json.loads(cached.read_text())

    text = write_outputs(plan, results, profiles, results_dir, report, total_wall_s=time.perf_counter() - t0)
    print("\n" + text)
    print(f"\nReport: {report}\nPer-episode CSV and force profile: {results_dir}")
    return report


# --------------------------------------------------------------------------------------- stages

def start_independent(plan: Plan, methods: list[str], pool) -> dict:
    """Submit the stages that need no demonstrations: every Diff-EDF estimator of ``plan``'s rows
    (``{"edf": {kind: future}}``) and, if a method needs it, the wrist localizer (``"localizer"``)."""
    needs_localizer = any(METHODS[m].localizer_of for m in methods)
    return {"edf": {kind: pool.submit(train_edf, plan, kind) for kind in edf_kinds(plan)},
            "localizer": pool.submit(train_localizer, plan) if needs_localizer else None}


def train_and_evaluate(plan: Plan, methods: list[str], views: dict[str, Path], pool,
                       independent: dict) -> tuple[dict[str, Path], list[Path]]:
    """Train every method and evaluate every row on ``pool`` (``plan.jobs`` subprocesses at a time),
    beside the stages of ``independent`` (:func:`start_independent`), which were submitted first.

    A row's evaluation starts as soon as its method's checkpoint exists (while the other trainings
    still run), so no core idles waiting for the slowest training. Every stage is submitted after the
    stages it waits for, so the pool's first-in-first-out queue cannot deadlock.
    """
    trains = {m: pool.submit(train, plan, METHODS[m], views[m]) for m in trained_methods(methods)}
    edf, localizer = independent["edf"], independent["localizer"]
    for m in [m for m in methods if METHODS[m].localizer_of]:  # another method's checkpoint with the localizer attached
        base = trains[METHODS[m].localizer_of]
        trains[m] = pool.submit(lambda m=m, base=base: attach(plan, METHODS[m], base.result(), localizer.result()))

    def evaluate_row(r: Row) -> Path:
        if r.key in DIFFEDF_ROWS:
            edf[DIFFEDF_ROWS[r.key]].result()
        return evaluate(plan, r, trains[r.method].result())

    evals = [pool.submit(evaluate_row, r) for r in plan.rows]
    ckpts = {m: f.result() for m, f in trains.items()}
    eval_dirs = [f.result() for f in evals]
    for f in [*edf.values(), *([localizer] if localizer else [])]:
        f.result()  # an estimator no row waited for still has to finish (and raise its error)
    return ckpts, eval_dirs


def start_forks(plan: Plan):
    """The fork server of :mod:`.preload`, started now (its imports overlap the first stages), or None
    where this platform has no ``forkserver``."""
    import multiprocessing as mp

    if "forkserver" not in mp.get_all_start_methods():
        return None
    from .preload import Forks

    forks = Forks({**base_env(), **thread_env(1 if plan.jobs > 1 else stage_threads())})
    forks.start()
    return forks


def stage(plan: Plan, name: str, cmd: list[str] | None, fn=None) -> None:
    """Run a stage (a subprocess ``cmd`` or an in-process ``fn``), timing wall and CPU seconds.

    With ``plan.jobs`` > 1 each subprocess gets one torch/OpenMP thread (one per core); with one
    job, the cores idle when the stage starts (``threads.stage_threads``).
    """
    import resource

    t = time.perf_counter()
    if cmd is not None:
        extra = thread_env(1 if plan.jobs > 1 else stage_threads())
        log = plan.log / (name.replace(" ", "_").replace(":", "_") + ".log")
        _, cpu = run_timed(cmd, log=log, stage=f"benchmark ({name})", extra_env=extra, forks=plan.forks)
    else:
        s0 = resource.getrusage(resource.RUSAGE_SELF)
        fn()
        s1 = resource.getrusage(resource.RUSAGE_SELF)
        cpu = s1.ru_utime + s1.ru_stime - s0.ru_utime - s0.ru_stime
    plan.timings[name] = {"wall_s": round(time.perf_counter() - t, 1), "cpu_s": round(cpu, 1)}
    (plan.out / "timings.json").write_text(json.dumps(plan.timings, indent=2))


def collect_cmd(plan: Plan, task: str = "insert") -> list[str]:
    prefix = TASK_DATA[task]
    r = plan.recipe(task)
    return [bin_path("lerobot-equicontact"), "collect", *([] if task == "insert" else ["--task", task]),
            "--output-repo-id", f"local/{prefix}_world", "--root", str(plan.out / "data" / f"{prefix}_world"),
            "--episodes", str(r["episodes"]), "--preset", "flat_in_dist", "--embodiment", plan.budget.embodiment,
            "--image-size", str(plan.budget.image_size), "--seed", str(plan.seed),
            *(["--lighting", r["lighting"]] if r["lighting"] != "world" else []),
            *(["--randomize-background"] if r["randomize_background"] else []),
            *(["--platform-surface"] if r["platform_surface"] else []),
            *(["--task-labels"] if r["aux_line_weight"] > 0 else [])]


def collect(plan: Plan, task: str = "insert") -> Path:
    """The task's world-frame demonstrations on the flat training platform (``collect``); the caller
    lists its command (:func:`collect_cmd`) in ``plan.commands``, so collects may run in threads."""
    prefix = TASK_DATA[task]
    world = plan.out / "data" / f"{prefix}_world"
    r = plan.recipe(task)
    cmd = collect_cmd(plan, task)
    labels = ()
    if r["aux_line_weight"] > 0:
        from ..envs.tasks import get_task_class

        labels = tuple(schema.label_key(k) for k in get_task_class(task).label_dims)
    if not has_episodes(world, r["episodes"], labels):  # absent, kept short by a stopped collect, or without the labels
        shutil.rmtree(world, ignore_errors=True)
        for target in ("ee", "world_pose", "world_pose_wrench"):  # views of the old data
            shutil.rmtree(plan.out / "data" / f"{prefix}_{target}", ignore_errors=True)
        stage(plan, "collect" if task == "insert" else f"collect {task}", cmd)
    return world


def view(plan: Plan, world: Path, target: str, task: str = "insert") -> Path:
    prefix = TASK_DATA[task]
    dst = plan.out / "data" / f"{prefix}_{target}"
    cmd = [bin_path("lerobot-equicontact"), "convert", "--repo-id", f"local/{prefix}_world", "--root", str(world),
           "--output-repo-id", f"local/{prefix}_{target}", "--output-root", str(dst), "--target", target]
    if (dst / "meta" / "info.json").exists():
        plan.commands.append(cmd)
        return dst
    shutil.rmtree(dst, ignore_errors=True)
    print("\n$ " + format_command(cmd) + "   (run in-process)", flush=True)

    def convert():
        if target == "ee":
            from ..datasets.convert import convert_dataset

            convert_dataset(f"local/{prefix}_world", f"local/{prefix}_{target}", root=world, output_root=dst, progress=False)
        else:
            from ..datasets.baselines import make_baseline_view

            make_baseline_view(target, f"local/{prefix}_world", f"local/{prefix}_{target}", root=world, output_root=dst)

    plan.commands.append(cmd)
    stage(plan, f"convert {target}" if task == "insert" else f"convert {task} {target}", None, convert)
    return dst


def train_cmd(plan: Plan, method: Method, dataset: Path, train_dir: Path) -> list[str]:
    m = plan.budget.model
    cmd = [bin_path("lerobot-train"), f"--policy.type={method.policy_type}",
           f"--dataset.repo_id=local/{TASK_DATA[method.task]}_{method.view}",
           f"--dataset.root={dataset}", f"--policy.device={plan.device}", "--policy.push_to_hub=false",
           "--policy.pretrained_backbone_weights=null"]
    if method.policy_type == "gcompact":
        cmd.append("--policy.text_encoder=null")
        if method.task != "insert":
            cmd.append(f"--policy.task={method.task}")  # the task's prompt set (same 12/12 features)
        if not plan.budget.reference_noise:
            cmd.append("--policy.reference_noise=false")
        if plan.recipe(method.task)["aux_line_weight"] > 0:  # G-CompACT only: ACT has no such head
            cmd.append(f"--policy.aux_line_weight={plan.recipe(method.task)['aux_line_weight']}")
    cmd += [f"--policy.{k}={v}" for k, v in m.items()]
    steps = plan.recipe(method.task)["train_steps"]
    cmd += ["--policy.n_action_steps=1", f"--policy.temporal_ensemble_coeff={TEMPORAL_ENSEMBLE_COEFF}",
            f"--steps={steps}", f"--batch_size={plan.batch_size}", "--num_workers=0",
            f"--save_freq={steps}", f"--log_freq={max(1, steps // 10)}",
            f"--seed={plan.seed}", f"--output_dir={train_dir}", "--wandb.enable=false"]
    return cmd


#: the command a kept training or evaluation came from (written after the stage): a resumed run reuses
#: the output only if the command is the same; outputs of before this stamp existed are reused as they are
STAMP = "benchmark_stage.json"


def _kept(out_dir: Path, done: Path, stamp: dict) -> bool:
    """``done`` exists and ``out_dir``'s stamp (if any) matches ``stamp``."""
    if not done.exists():
        return False
    try:
        return json.loads((out_dir / STAMP).read_text()) == stamp
    except FileNotFoundError:
        return True
    except (OSError, ValueError):
        return False


def _write_stamp(out_dir: Path, stamp: dict) -> None:
    (out_dir / STAMP).write_text(json.dumps(stamp, indent=1))


def _checkpoint_version(ckpt: Path) -> int:
    """The checkpoint's weights file's mtime (ns): an evaluation of an older training is not reused."""
    try:
        return (ckpt / "model.safetensors").stat().st_mtime_ns
    except OSError:
        return 0


def train(plan: Plan, method: Method, dataset: Path) -> Path:
    train_dir = plan.out / "train" / method.key
    ckpt = train_dir / "checkpoints" / "last" / "pretrained_model"
    cmd = train_cmd(plan, method, dataset, train_dir)
    stamp = {"cmd": [str(a) for a in cmd]}
    if not _kept(train_dir, ckpt, stamp):  # absent, or trained by another command (e.g. an older recipe)
        shutil.rmtree(train_dir, ignore_errors=True)
        stage(plan, f"train {method.key}", cmd)
        _write_stamp(train_dir, stamp)
    return ckpt


def edf_kinds(plan: Plan) -> list[str]:
    """The Diff-EDF checkpoints the selected rows need (``protocol.DIFFEDF_ROWS``), in a fixed order."""
    return sorted({DIFFEDF_ROWS[r.key] for r in plan.rows if r.key in DIFFEDF_ROWS})


def edf_scenes(plan: Plan, kind: str = "budget") -> int:
    return plan.budget.edf_scenes if kind == "budget" else min(PAPER_EDF_SCENES, plan.budget.edf_scenes)


def edf_dir(plan: Plan, kind: str = "budget") -> Path:
    return plan.out / "train" / ("diffedf" if kind == "budget" else f"diffedf{edf_scenes(plan, kind)}")


def train_edf_cmd(plan: Plan, kind: str = "budget") -> list[str]:
    """``--no-eval``: the rows measure the estimator in the loop; its RMSE on its own training scenes
    (a third of a minute of one core for 100 scenes) is not part of the report."""
    return [bin_path("lerobot-equicontact"), "train-edf", "--output-dir", str(edf_dir(plan, kind)),
            "--num-scenes", str(edf_scenes(plan, kind)), "--steps", str(plan.budget.edf_steps),
            "--seed", str(plan.seed), "--no-eval"]


def train_edf(plan: Plan, kind: str = "budget") -> Path:
    """A Diff-EDF reference-frame estimator of the full-pipeline rows (``train-edf``)."""
    out = edf_dir(plan, kind)
    if not (out / "model.safetensors").exists():
        shutil.rmtree(out, ignore_errors=True)
        stage(plan, f"train {out.name}", train_edf_cmd(plan, kind))
    return out


def trained_methods(methods: list[str]) -> list[str]:
    """The methods that ``lerobot-train`` trains for ``methods`` (a localizer method's base included)."""
    out = {METHODS[m].localizer_of or m for m in methods}
    return sorted(out)


def localizer_dir(plan: Plan) -> Path:
    return plan.out / "train" / "localizer"


def train_localizer_cmd(plan: Plan) -> list[str]:
    return [bin_path("lerobot-equicontact"), "train-localizer", "--output-dir", str(localizer_dir(plan)),
            "--frames", str(plan.budget.localizer_frames), "--steps", str(plan.budget.localizer_steps),
            "--image-size", str(plan.budget.image_size), "--seed", str(plan.seed)]


def train_localizer(plan: Plan) -> Path:
    """The wrist localizer of the ``equicontact_wrist`` rows (``train-localizer``)."""
    out = localizer_dir(plan)
    if not (out / "model.safetensors").exists():
        shutil.rmtree(out, ignore_errors=True)
        stage(plan, "train localizer", train_localizer_cmd(plan))
    return out


def attach_cmd(plan: Plan, method: Method) -> list[str]:
    base = plan.out / "train" / method.localizer_of / "checkpoints" / "last" / "pretrained_model"
    return [bin_path("lerobot-equicontact"), "attach-localizer", "--policy", str(base), "--localizer",
            str(localizer_dir(plan)), "--output-dir", str(plan.out / "train" / method.key / "pretrained_model")]


def attach(plan: Plan, method: Method, base_ckpt: Path, localizer: Path) -> Path:
    """``method.localizer_of``'s checkpoint with the wrist localizer attached (``attach-localizer``)."""
    ckpt = plan.out / "train" / method.key / "pretrained_model"
    if not (ckpt / "model.safetensors").exists():
        shutil.rmtree(ckpt.parent, ignore_errors=True)
        stage(plan, f"attach {method.key}", attach_cmd(plan, method))
    return ckpt


def env_kwargs(plan: Plan, task: str = "insert") -> dict:
    """The evaluation env's settings common to the rows of methods trained on ``task``."""
    kw = {"embodiment": plan.budget.embodiment, "image_size": plan.budget.image_size, "clip_actions": True}
    if plan.budget.episode_length:
        kw["episode_length"] = plan.budget.episode_length
    lighting = plan.recipe(task)["lighting"]
    if lighting != "world":
        kw["lighting"] = lighting
    if plan.recipe(task)["platform_surface"]:
        kw["platform_surface"] = True
    return kw


def eval_cmd(plan: Plan, row: Row, ckpt: Path, eval_dir: Path) -> list[str]:
    kw = env_kwargs(plan, METHODS[row.method].task)
    env = [f"--env.{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in kw.items()]
    backend = ([f"--policy.inference_backend={gcompact_backend(plan.device)}"]
               if METHODS[row.method].policy_type == "gcompact" else [])
    coeff = plan.recipe(METHODS[row.method].task)["temporal_ensemble_coeff"]
    if coeff != TEMPORAL_ENSEMBLE_COEFF:  # the task's evaluation ensembling (the checkpoint saved the default)
        backend.append(f"--policy.temporal_ensemble_coeff={coeff}")
    return [bin_path("lerobot-eval"), f"--policy.path={ckpt}", f"--policy.device={plan.device}", *backend,
            "--env.type=equicontact_pih", f"--env.preset={row.scenario}", *env, *row.env_flags,
            *([f"--env.reference=diffedf:{edf_dir(plan, DIFFEDF_ROWS[row.key])}"] if row.key in DIFFEDF_ROWS else []),
            f"--eval.n_episodes={plan.eval_episodes}",
            f"--eval.batch_size={min(plan.budget.eval_batch_size, plan.eval_episodes)}",
            *([] if plan.budget.eval_async_envs else ["--eval.use_async_envs=false"]),
            f"--seed={plan.eval_seed}", f"--output_dir={eval_dir}"]


def evaluate(plan: Plan, row: Row, ckpt: Path) -> Path:
    eval_dir = plan.out / "eval" / f"{row.key}__{row.scenario}"
    cmd = eval_cmd(plan, row, ckpt, eval_dir)
    stamp = {"cmd": [str(a) for a in cmd], "checkpoint": _checkpoint_version(ckpt)}
    if not _kept(eval_dir, eval_dir / "eval_info.json", stamp):
        shutil.rmtree(eval_dir, ignore_errors=True)
        stage(plan, f"eval {row.id}", cmd)
        _write_stamp(eval_dir, stamp)
    return eval_dir
