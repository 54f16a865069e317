"""``lerobot-equicontact benchmark``: the paper's tables, reproduced in the simulator.

Protocol (paper Sec. "Peg-in-Hole Benchmark Results"; docs/results.md states the measured numbers):

1. ``collect`` scripted-expert demonstrations on the fixed flat platform only (start poses
   randomized): ONE world-frame dataset feeds every method;
2. dataset views: ``convert --target ee`` (EquiContact), ``--target world_pose`` (ACT: world pose in,
   world pose out) and ``--target world_pose_wrench`` (CompACT: world pose + F/T in, world pose +
   gains out);
3. ``lerobot-train`` each policy with the same steps, batch, seed and transformer sizes: LeRobot's
   own ``act`` for the baselines, ``gcompact`` (reference-noise augmentation on) for EquiContact;
4. ``lerobot-eval`` every row of Table "Benchmark Results" and Table "extreme transformations" with
   the same evaluation seeds (episode ``i`` of every row uses env seed ``--eval-seed + i``):
   ACT w/o GAC (``controller=stiff``, safety stop), ACT w/ GAC (fixed high gains), CompACT
   (``policy_frame=world_wrench``), EquiContact (``policy_frame=ee``) with ground-truth reference
   frames perturbed like the paper's Diff-EDF errors and with exact ground truth;
5. force profiles: a few in-process rollouts per method (checkpoints loaded with
   ``from_pretrained``), the EE-frame wrench logged every step, plotted like the paper's Fig.
   force-profile comparison;
6. the report (markdown tables next to the paper's numbers, per-episode CSV, commands, budget, CPU
   time, machine), printed at the end.

Stages whose outputs exist are skipped (an interrupted run resumes); ``--force`` redoes them.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UserError
from ._args import positive_int
from ._pipeline import _bin, _format, _read_episodes, _run_timed

#: Per-axis uniform reference noise whose RMS (a / sqrt(3)) is the middle of the paper's Diff-EDF
#: RMSE range (Table "RMSE of Diff-EDF": 6-14 mm, 4-16 deg): a = 17.3 mm -> RMS 10 mm; 17.3 deg -> 10 deg.
DIFFEDF_LIKE_POSITION_NOISE = 0.0173
DIFFEDF_LIKE_ROTATION_NOISE_DEG = 17.3


@dataclass(frozen=True)
class Budget:
    episodes: int
    train_steps: int
    batch_size: int
    eval_episodes: int
    image_size: int
    variant: str
    model: dict
    episode_length: int | None = None  # None: the env's default (300 steps = 10 s)
    force_episodes: int = 3
    eval_batch_size: int = 2
    #: G-CompACT's training-time reference-noise augmentation (the paper's +-20 mm, +-8 deg). Off in
    #: the CPU budgets: with wrist cameras trained from scratch for ~1000 steps the policy cannot
    #: localize the hole from vision, and with the noise on it scores 0 everywhere (docs/policy.md).
    reference_noise: bool = True
    #: Diff-EDF training (``train-edf``) for the full-pipeline rows. 100 scenes / 3000 steps (5 min on
    #: the CPU): with 20 scenes / 1500 steps the estimator overfit its scenes (0.2 mm on them, 4-8 mm
    #: on new ones) and the rows scored 8/20 and 12/20 instead of 17/20 (docs/results.md).
    edf_steps: int = 3000
    edf_scenes: int = 100
    note: str = ""


SMALL_MODEL = {"dim_model": 128, "dim_feedforward": 512, "n_encoder_layers": 2, "n_decoder_layers": 1,
               "n_vae_encoder_layers": 2, "chunk_size": 30, "optimizer_lr": 3e-4, "optimizer_lr_backbone": 3e-5}
PAPER_MODEL = {"dim_model": 512, "dim_feedforward": 3200, "n_encoder_layers": 4, "n_decoder_layers": 1,
               "n_vae_encoder_layers": 4, "chunk_size": 60, "optimizer_lr": 1e-5, "optimizer_lr_backbone": 1e-5}
TINY_MODEL = {"dim_model": 32, "dim_feedforward": 64, "n_encoder_layers": 1, "n_decoder_layers": 1,
              "n_vae_encoder_layers": 1, "chunk_size": 5, "optimizer_lr": 1e-4, "optimizer_lr_backbone": 1e-5}

BUDGETS: dict[str, Budget] = {
    "tiny": Budget(2, 2, 2, 1, 32, "floating", TINY_MODEL, episode_length=15, force_episodes=1, eval_batch_size=1,
                   reference_noise=False, edf_steps=2, edf_scenes=2, note="smoke test only: the numbers mean nothing"),
    "small": Budget(30, 1000, 8, 20, 64, "floating", SMALL_MODEL, force_episodes=2, eval_batch_size=1,
                    reference_noise=False, note="the default: 44 min on a free 2-core CPU (--jobs 2), docs/results.md"),
    "full": Budget(100, 30000, 16, 20, 128, "arm", PAPER_MODEL, force_episodes=5, eval_batch_size=10,
                   note="for a GPU machine (--device cuda): the 7-DoF arm, paper-size transformer"),
}


@dataclass(frozen=True)
class Method:
    """A trained policy: which dataset view, which LeRobot policy type."""

    key: str
    policy_type: str
    view: str  # "ee" | "world_pose" | "world_pose_wrench"


METHODS = {
    "act": Method("act", "act", "world_pose"),
    "compact": Method("compact", "act", "world_pose_wrench"),
    "equicontact": Method("equicontact", "gcompact", "ee"),
}


@dataclass(frozen=True)
class Row:
    """One evaluated row: a method's checkpoint executed on a scenario with env flags."""

    key: str  # e.g. "act_wo_gac"
    name: str
    method: str
    observation: str
    action: str
    scenario: str
    env_flags: tuple[str, ...]
    table: str  # "benchmark" | "extreme"
    paper: str = ""

    @property
    def id(self) -> str:
        return f"{self.key}:{self.scenario}"


SCENARIO_NAMES = {"flat_in_dist": "Flat platform (In-Dist.)", "flat_ood": "Flat platform (OOD)",
                  "tilted_30": "Tilted platform (30 deg, OOD)", "y45": "45 deg in y", "x90": "90 deg in x",
                  "x135": "135 deg in x"}

_NOISY = ("--env.policy_frame=ee", "--env.reference=noisy",
          f"--env.reference_position_noise={DIFFEDF_LIKE_POSITION_NOISE}",
          f"--env.reference_rotation_noise_deg={DIFFEDF_LIKE_ROTATION_NOISE_DEG}")
_GT = ("--env.policy_frame=ee", "--env.reference=ground_truth")
_REGISTRATION = ("--env.policy_frame=ee", "--env.reference=registration")
#: The Diff-EDF rows get ``--env.reference=diffedf:<checkpoint of the train-edf stage>`` at run time.
_DIFFEDF = ("--env.policy_frame=ee",)
_EQ_OBS, _EQ_ACT = "[GCEV, FT]", "[Relative Pose, Gains]"

ROWS: tuple[Row, ...] = (
    Row("act_wo_gac", "ACT w/o GAC", "act", "[World Pose]", "[World Pose]", "flat_in_dist",
        ("--env.controller=stiff", "--env.action_type=pose"), "benchmark", "1 / 5"),
    Row("act_w_gac", "ACT w/ GAC", "act", "[World Pose]", "[World Pose]", "flat_in_dist",
        ("--env.controller=gac", "--env.action_type=pose"), "benchmark", "18 / 20"),
    Row("compact", "CompACT", "compact", "[World Pose, FT]", "[World Pose, Gains]", "flat_in_dist",
        ("--env.policy_frame=world_wrench",), "benchmark", "19 / 20"),
    Row("compact", "CompACT", "compact", "[World Pose, FT]", "[World Pose, Gains]", "flat_ood",
        ("--env.policy_frame=world_wrench",), "benchmark", "0 / 10"),
    Row("equicontact_noisy", "EquiContact (reference: ground truth + Diff-EDF-like noise)", "equicontact", _EQ_OBS, _EQ_ACT,
        "flat_ood", _NOISY, "benchmark", "20 / 20 (Diff-EDF)"),
    Row("equicontact_noisy", "EquiContact (reference: ground truth + Diff-EDF-like noise)", "equicontact", _EQ_OBS, _EQ_ACT,
        "tilted_30", _NOISY, "benchmark", "19 / 20 (Diff-EDF)"),
    Row("equicontact_gt", "EquiContact (reference: exact ground truth)", "equicontact", _EQ_OBS, _EQ_ACT,
        "flat_ood", _GT, "benchmark", "-"),
    Row("equicontact_gt", "EquiContact (reference: exact ground truth)", "equicontact", _EQ_OBS, _EQ_ACT,
        "tilted_30", _GT, "benchmark", "-"),
    Row("equicontact_registration", "EquiContact (reference: point-cloud registration)", "equicontact", _EQ_OBS, _EQ_ACT,
        "tilted_30", _REGISTRATION, "benchmark", "-"),
    Row("equicontact_diffedf", "EquiContact (reference: Diff-EDF, full pipeline)", "equicontact", _EQ_OBS, _EQ_ACT,
        "flat_ood", _DIFFEDF, "benchmark", "20 / 20"),
    Row("equicontact_diffedf", "EquiContact (reference: Diff-EDF, full pipeline)", "equicontact", _EQ_OBS, _EQ_ACT,
        "tilted_30", _DIFFEDF, "benchmark", "19 / 20"),
    Row("equicontact_gt", "EquiContact (ground truth)", "equicontact", _EQ_OBS, _EQ_ACT, "y45", _GT, "extreme", "10 / 10"),
    Row("equicontact_gt", "EquiContact (ground truth)", "equicontact", _EQ_OBS, _EQ_ACT, "x90", _GT, "extreme", "9 / 10"),
    Row("equicontact_gt", "EquiContact (ground truth)", "equicontact", _EQ_OBS, _EQ_ACT, "x135", _GT, "extreme", "10 / 10"),
)

#: Force-profile rollouts (paper Fig. force-profile comparison): row key -> env flags, on flat_in_dist.
FORCE_ROWS = {
    "act_w_gac": ("ACT w/ GAC", "act", {"controller": "gac", "action_type": "pose"}),
    "compact": ("CompACT", "compact", {"policy_frame": "world_wrench"}),
    "equicontact_gt": ("EquiContact", "equicontact", {"policy_frame": "ee", "reference": "ground_truth"}),
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "benchmark",
        help="reproduce the paper's benchmark tables in simulation (collect -> views -> train x3 -> evaluate -> report)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--output-dir", type=Path, default=Path("outputs/benchmark"), help="data, checkpoints, eval outputs")
    p.add_argument("--budget", choices=sorted(BUDGETS), default="small",
                   help="small (default, ~1 h on a 2-core CPU), full (GPU machine), tiny (smoke test)")
    p.add_argument("--episodes", type=positive_int, default=None, help="override: expert demonstrations")
    p.add_argument("--train-steps", type=positive_int, default=None, help="override: optimisation steps (every method)")
    p.add_argument("--batch-size", type=positive_int, default=None, help="override: training batch size")
    p.add_argument("--eval-episodes", type=positive_int, default=None, help="override: evaluation episodes per row")
    p.add_argument("--force-episodes", type=positive_int, default=None, help="override: force-profile rollouts per method")
    p.add_argument("--rows", nargs="+", default=None, metavar="ROW:SCENARIO",
                   help="evaluate only these rows (e.g. compact:flat_ood); default all: " + " ".join(r.id for r in ROWS))
    p.add_argument("--results-dir", type=Path, default=None,
                   help="where the CSVs and the force-profile PNG go (default <output-dir>/results)")
    p.add_argument("--report", type=Path, default=None, help="markdown report path (default <results-dir>/results.md)")
    p.add_argument("--device", default="cpu", help="torch device for training and evaluation")
    p.add_argument("--seed", type=int, default=0, help="collection and training seed")
    p.add_argument("--eval-seed", type=int, default=1000, help="first evaluation seed, shared by every row")
    p.add_argument("--jobs", type=positive_int, default=2,
                   help="trainings/evaluations run in parallel, one torch thread each (default 2: one per core)")
    p.add_argument("--no-force-profile", action="store_true", help="skip the force-profile rollouts")
    p.add_argument("--force", action="store_true", help="redo stages whose outputs exist")
    p.set_defaults(func=run)


@dataclass
class _Plan:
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
    timings: dict = field(default_factory=dict)
    commands: list[list[str]] = field(default_factory=list)  # argv of every stage; the report prints them portably


def select_rows(ids: list[str] | None) -> list[Row]:
    """The rows named ``key:scenario`` (all rows when ``ids`` is None); unknown ids are an error."""
    if not ids:
        return list(ROWS)
    known = {r.id: r for r in ROWS}
    unknown = [i for i in ids if i not in known]
    if unknown:
        raise UserError(f"benchmark: --rows: unknown row(s) {unknown}; choose from {sorted(known)}.")
    return [known[i] for i in ids]


def run(args: argparse.Namespace) -> int:
    budget = BUDGETS[args.budget]
    out = args.output_dir.resolve()
    results_dir = (args.results_dir or out / "results").resolve()
    report = (args.report or results_dir / "results.md").resolve()
    plan = _Plan(
        out=out, budget_name=args.budget, budget=budget,
        episodes=args.episodes or budget.episodes, train_steps=args.train_steps or budget.train_steps,
        batch_size=args.batch_size or budget.batch_size, eval_episodes=args.eval_episodes or budget.eval_episodes,
        force_episodes=budget.force_episodes if args.force_episodes is None else args.force_episodes,
        rows=select_rows(args.rows), device=args.device, seed=args.seed, eval_seed=args.eval_seed,
        log=out / "logs", jobs=max(1, args.jobs),
    )
    if args.force:
        for d in ("data", "train", "eval", "force_profile", "timings.json"):
            p = out / d
            shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    timings_path = out / "timings.json"
    plan.timings = json.loads(timings_path.read_text()) if timings_path.exists() else {}
    t0 = time.perf_counter()

    def save_timings():
        timings_path.write_text(json.dumps(plan.timings, indent=2))

    methods = sorted({r.method for r in plan.rows})
    world = _collect(plan)
    save_timings()
    views = {m: _view(plan, world, METHODS[m].view) for m in methods}
    save_timings()
    ckpts, eval_dirs = _train_and_evaluate(plan, methods, views)
    plan.commands += [_train_cmd(plan, METHODS[m], views[m], plan.out / "train" / m) for m in methods]
    if any(r.key == DIFFEDF_ROW for r in plan.rows):
        plan.commands.append(_train_edf_cmd(plan))
    save_timings()

    from ..benchmark.report import EvalResult, write_outputs

    plan.commands += [_eval_cmd(plan, r, ckpts[r.method], plan.out / "eval" / f"{r.key}__{r.scenario}") for r in plan.rows]
    results = [EvalResult(row=r, episodes=_read_episodes(d), first_seed=plan.eval_seed) for r, d in zip(plan.rows, eval_dirs)]

    profiles = {}
    if not args.no_force_profile and plan.force_episodes > 0:
        from ..benchmark.force_profile import force_profiles

        wanted = {k: v for k, v in FORCE_ROWS.items() if v[1] in ckpts}
        t, c = time.perf_counter(), time.process_time()
        cached = out / "force_profile" / "profiles.json"
        if not cached.exists():
            cmd_note = f"in-process rollouts ({plan.force_episodes} per method, seeds {plan.eval_seed}..)"
            print(f"\nForce profiles: {cmd_note}", flush=True)
            profiles = force_profiles(
                {k: (name, ckpts[m], env_overrides) for k, (name, m, env_overrides) in wanted.items()},
                n_episodes=plan.force_episodes, first_seed=plan.eval_seed, device=plan.device,
                env_kwargs=_env_kwargs(plan),
            )
            cached.parent.mkdir(parents=True, exist_ok=True)
            cached.write_text(json.dumps(profiles))
            plan.timings["force_profile"] = {"wall_s": round(time.perf_counter() - t, 1),
                                             "cpu_s": round(time.process_time() - c, 1)}
            save_timings()
        profiles = json.loads(cached.read_text())

    text = write_outputs(plan, results, profiles, results_dir, report, total_wall_s=time.perf_counter() - t0)
    print("\n" + text)
    print(f"\nReport: {report}\nPer-episode CSV and force profile: {results_dir}")
    return 0


# --------------------------------------------------------------------------------------- stages

def _train_and_evaluate(plan: _Plan, methods: list[str], views: dict[str, Path]) -> tuple[dict[str, Path], list[Path]]:
    """Train every method and evaluate every row, ``plan.jobs`` subprocesses at a time.

    Trainings are queued first; a row's evaluation starts as soon as its method's checkpoint exists
    (while the other trainings still run), so no core idles waiting for the slowest training.
    """
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=plan.jobs) as pool:
        trains = {m: pool.submit(_train, plan, METHODS[m], views[m]) for m in methods}
        edf = pool.submit(_train_edf, plan) if any(r.key == DIFFEDF_ROW for r in plan.rows) else None

        def evaluate(r: Row) -> Path:
            if r.key == DIFFEDF_ROW:
                edf.result()
            return _evaluate(plan, r, trains[r.method].result())

        evals = [pool.submit(evaluate, r) for r in plan.rows]
        ckpts = {m: f.result() for m, f in trains.items()}
        eval_dirs = [f.result() for f in evals]
    return ckpts, eval_dirs


def _stage(plan: _Plan, name: str, cmd: list[str] | None, fn=None) -> None:
    """Run a stage (a subprocess ``cmd`` or an in-process ``fn``), timing wall and CPU seconds.

    With ``--jobs`` > 1 each subprocess gets one torch/OpenMP thread (one per core).
    """
    import resource

    t = time.perf_counter()
    if cmd is not None:
        extra = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"} if plan.jobs > 1 else None
        log = plan.log / (name.replace(" ", "_").replace(":", "_") + ".log")
        _, cpu = _run_timed(cmd, log=log, stage=f"benchmark ({name})", extra_env=extra)
    else:
        s0 = resource.getrusage(resource.RUSAGE_SELF)
        fn()
        s1 = resource.getrusage(resource.RUSAGE_SELF)
        cpu = s1.ru_utime + s1.ru_stime - s0.ru_utime - s0.ru_stime
    plan.timings[name] = {"wall_s": round(time.perf_counter() - t, 1), "cpu_s": round(cpu, 1)}
    (plan.out / "timings.json").write_text(json.dumps(plan.timings, indent=2))


def _collect(plan: _Plan) -> Path:
    world = plan.out / "data" / "pih_world"
    cmd = [_bin("lerobot-equicontact"), "collect", "--output-repo-id", "local/pih_world", "--root", str(world),
           "--episodes", str(plan.episodes), "--preset", "flat_in_dist", "--variant", plan.budget.variant,
           "--image-size", str(plan.budget.image_size), "--seed", str(plan.seed)]
    plan.commands.append(cmd)
    if not (world / "meta" / "info.json").exists():
        shutil.rmtree(world, ignore_errors=True)
        _stage(plan, "collect", cmd)
    return world


def _view(plan: _Plan, world: Path, target: str) -> Path:
    dst = plan.out / "data" / f"pih_{target}"
    cmd = [_bin("lerobot-equicontact"), "convert", "--repo-id", "local/pih_world", "--root", str(world),
           "--output-repo-id", f"local/pih_{target}", "--output-root", str(dst), "--target", target]
    if (dst / "meta" / "info.json").exists():
        plan.commands.append(cmd)
        return dst
    shutil.rmtree(dst, ignore_errors=True)
    print("\n$ " + _format(cmd) + "   (run in-process)", flush=True)

    def convert():
        if target == "ee":
            from ..datasets.convert import convert_dataset

            convert_dataset("local/pih_world", f"local/pih_{target}", root=world, output_root=dst, progress=False)
        else:
            from ..datasets.baselines import make_baseline_view

            make_baseline_view(target, "local/pih_world", f"local/pih_{target}", root=world, output_root=dst)

    plan.commands.append(cmd)
    _stage(plan, f"convert {target}", None, convert)
    return dst


def _train_cmd(plan: _Plan, method: Method, dataset: Path, train_dir: Path) -> list[str]:
    m = plan.budget.model
    cmd = [_bin("lerobot-train"), f"--policy.type={method.policy_type}", f"--dataset.repo_id=local/pih_{method.view}",
           f"--dataset.root={dataset}", f"--policy.device={plan.device}", "--policy.push_to_hub=false",
           "--policy.pretrained_backbone_weights=null"]
    if method.policy_type == "gcompact":
        cmd.append("--policy.text_encoder=null")
        if not plan.budget.reference_noise:
            cmd.append("--policy.reference_noise=false")
    cmd += [f"--policy.{k}={v}" for k, v in m.items()]
    cmd += ["--policy.n_action_steps=1", "--policy.temporal_ensemble_coeff=0.01",
            f"--steps={plan.train_steps}", f"--batch_size={plan.batch_size}", "--num_workers=0",
            f"--save_freq={plan.train_steps}", f"--log_freq={max(1, plan.train_steps // 10)}",
            f"--seed={plan.seed}", f"--output_dir={train_dir}", "--wandb.enable=false"]
    return cmd


def _train(plan: _Plan, method: Method, dataset: Path) -> Path:
    train_dir = plan.out / "train" / method.key
    ckpt = train_dir / "checkpoints" / "last" / "pretrained_model"
    cmd = _train_cmd(plan, method, dataset, train_dir)
    if not ckpt.exists():
        shutil.rmtree(train_dir, ignore_errors=True)
        _stage(plan, f"train {method.key}", cmd)
    return ckpt


DIFFEDF_ROW = "equicontact_diffedf"


def _edf_dir(plan: _Plan) -> Path:
    return plan.out / "train" / "diffedf"


def _train_edf_cmd(plan: _Plan) -> list[str]:
    return [_bin("lerobot-equicontact"), "train-edf", "--output-dir", str(_edf_dir(plan)),
            "--num-scenes", str(plan.budget.edf_scenes), "--steps", str(plan.budget.edf_steps),
            "--seed", str(plan.seed)]


def _train_edf(plan: _Plan) -> Path:
    """The Diff-EDF reference-frame estimator of the full-pipeline rows (``train-edf``)."""
    out = _edf_dir(plan)
    if not (out / "model.safetensors").exists():
        shutil.rmtree(out, ignore_errors=True)
        _stage(plan, "train diffedf", _train_edf_cmd(plan))
    return out


def _env_kwargs(plan: _Plan) -> dict:
    kw = {"variant": plan.budget.variant, "image_size": plan.budget.image_size, "clip_actions": True}
    if plan.budget.episode_length:
        kw["episode_length"] = plan.budget.episode_length
    return kw


def _eval_cmd(plan: _Plan, row: Row, ckpt: Path, eval_dir: Path) -> list[str]:
    env = [f"--env.{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in _env_kwargs(plan).items()]
    return [_bin("lerobot-eval"), f"--policy.path={ckpt}", f"--policy.device={plan.device}",
            "--env.type=equicontact_pih", f"--env.preset={row.scenario}", *env, *row.env_flags,
            *([f"--env.reference=diffedf:{_edf_dir(plan)}"] if row.key == DIFFEDF_ROW else []),
            f"--eval.n_episodes={plan.eval_episodes}",
            f"--eval.batch_size={min(plan.budget.eval_batch_size, plan.eval_episodes)}",
            f"--seed={plan.eval_seed}", f"--output_dir={eval_dir}"]


def _evaluate(plan: _Plan, row: Row, ckpt: Path) -> Path:
    eval_dir = plan.out / "eval" / f"{row.key}__{row.scenario}"
    cmd = _eval_cmd(plan, row, ckpt, eval_dir)
    if not (eval_dir / "eval_info.json").exists():
        shutil.rmtree(eval_dir, ignore_errors=True)
        _stage(plan, f"eval {row.id}", cmd)
    return eval_dir
