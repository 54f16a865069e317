"""The benchmark's protocol: budgets, model sizes, methods, evaluated rows and noise constants.

Plain tables (frozen dataclasses, tuples, dicts), no argparse and no heavy imports: the command
(``lerobot-equicontact benchmark``, ``lerobot_equicontact/cli/benchmark.py``) parses its flags
against them and :mod:`lerobot_equicontact.benchmark.runner` executes them. The paper's section
"Peg-in-Hole Benchmark Results"; docs/results.md states the measured numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import UserError
from ..geometry.noise import PAPER_REFERENCE_NOISE

#: Per-axis uniform reference noise whose RMS (a / sqrt(3)) is the middle of the paper's Diff-EDF
#: RMSE range (Table "RMSE of Diff-EDF": 6-14 mm, 4-16 deg): a = 17.3 mm -> RMS 10 mm; 17.3 deg -> 10 deg.
DIFFEDF_LIKE_POSITION_NOISE = 0.0173
DIFFEDF_LIKE_ROTATION_NOISE_DEG = 17.3
#: Issue #13's evaluation noise: the paper's training noise of its final place model, drawn per episode.
PAPER_POSITION_NOISE = PAPER_REFERENCE_NOISE.position
PAPER_ROTATION_NOISE_DEG = PAPER_REFERENCE_NOISE.rotation_deg


@dataclass(frozen=True)
class Budget:
    episodes: int
    train_steps: int
    batch_size: int
    eval_episodes: int
    image_size: int
    embodiment: str
    model: dict
    episode_length: int | None = None  # None: the env's default (300 steps = 10 s)
    lighting: str = "world"  # the env's lighting for demonstrations and evaluations (envs.scene.LIGHTINGS)
    force_episodes: int = 3
    eval_batch_size: int = 2
    #: ``lerobot-eval --eval.use_async_envs``: one process per env (LeRobot's default) or all envs in the
    #: evaluating process. The CPU budgets run their rows two at a time on two cores, so subprocess envs
    #: would only compete with the other row; in-process envs keep one core per row.
    eval_async_envs: bool = True
    #: G-CompACT's training-time reference-noise augmentation (the paper's +-20 mm, +-8 deg). Off in
    #: the CPU budgets: with wrist cameras trained from scratch for ~1000 steps the policy cannot
    #: localize the hole from vision, and with the noise on it scores 0 everywhere (docs/policy.md).
    reference_noise: bool = True
    #: Diff-EDF training (``train-edf``) for the full-pipeline rows. 100 scenes / 3000 steps (5 min on
    #: the CPU): with 20 scenes / 1500 steps the estimator overfit its scenes (0.2 mm on them, 4-8 mm
    #: on new ones) and the rows scored 8/20 and 12/20 instead of 17/20 (docs/results.md).
    edf_steps: int = 3000
    edf_scenes: int = 100
    #: The wrist localizer of the "wrist cameras" rows (``train-localizer``): rendered frames and steps.
    localizer_frames: int = 6000
    localizer_steps: int = 2000
    #: the report's tables whose rows run when ``--rows`` is not given (:data:`TABLES`)
    tables: tuple[str, ...] = ("benchmark", "extreme", "coarse", "tasks")
    note: str = ""
    #: per-task changes of the recipe, ``{task: {"episodes" | "train_steps" | "lighting": value}}``,
    #: for every method trained on that task's demonstrations (its collect, trainings and rows); an
    #: explicit ``--episodes`` / ``--train-steps`` / ``--lighting`` overrides them (:data:`TASK_RECIPE_KEYS`)
    task_recipes: dict = field(default_factory=dict)


#: What a budget's ``task_recipes`` may change (``temporal_ensemble_coeff``: the evaluation's, as
#: ``lerobot-eval --policy.temporal_ensemble_coeff``; training does not use it; ``randomize_background``:
#: the demonstrations', ``collect --randomize-background``; the evaluations keep the fixed table;
#: ``platform_surface``: the scene's, for demonstrations and evaluations alike; ``aux_line_weight``: G-CompACT's
#: ``--policy.aux_line_weight``, with ``collect --task-labels`` for its target; the CompACT baseline trains as before).
TASK_RECIPE_KEYS = ("episodes", "train_steps", "lighting", "temporal_ensemble_coeff", "randomize_background",
                    "platform_surface", "aux_line_weight")
#: ACT's temporal-ensembling coefficient (the paper's and ACT's 0.01: nearly uniform weights, the
#: oldest slightly favoured), saved with every benchmark checkpoint.
TEMPORAL_ENSEMBLE_COEFF = 0.01
#: Screwing on the CPU budget (issue #15, docs/results.md "Screwing with a light that moves with the
#: wrist cameras"): 100 demonstrations and 3000 steps (30 x 1000 left the search unlearned: 15/16/14
#: on flat OOD, tilted 30, y45) under the light that moves with the cameras (x135: 17/20 instead of 11/20),
#: evaluated with the newest chunk predictions weighted most, as wiping (docs/results.md "Screwing: the
#: rotation stops short"; with 0.01 the executed action averages a chunk's predictions made up to 1 s ago):
#: 20/20/20/15/16, 20 x5 and 19/20/20/20/19 on the five unseen poses at seeds 0, 1, 2 on the 2026-12-24 VM,
#: against 76, 77 and 82 of 100 with 0.01 on the same checkpoints. Since 2026-12-24 (docs/results.md
#: "Screwing with the platform surface") with wiping's plate around the board, so the wrist cameras see the
#: same scene on every pose: 20/20/20/19/20, 19/20/20/19/20 and 20 x5 (seed 0's x90: 19 instead of 15).
SCREW_CPU_RECIPE = {"episodes": 100, "train_steps": 3000, "lighting": "wrist", "temporal_ensemble_coeff": -0.1,
                    "platform_surface": True}
#: Wiping on the CPU budget (issue #15, docs/results.md "Wiping with a platform surface under the wrist
#: light"): evaluated with the newest chunk predictions weighted most (w_i = exp(0.1 i), i = 0 the
#: oldest; with 0.01 the executed action averages predictions made up to 1 s ago, before the ink ahead
#: was in view), under the light that moves with the wrist cameras and with a plate around the board
#: that moves with the platform, so the wrist cameras see the same scene on every pose: 20/20 on all
#: five unseen poses at seed 0 (15-18 at seeds 1 and 2, the same instances failing on every pose),
#: where the world light and the bare board left x90 or x135 at 13-14. Since 2026-12-24 (docs/results.md
#: "Wiping: finer image features and a line loss") G-CompACT also learns to locate the line: the auxiliary
#: marker-line loss at weight 0.3 gave 20 x5, 20 x5 and 18/18/17/17/18 at seeds 0, 1, 2 (weight 1: 12-18).
WIPE_CPU_RECIPE = {"temporal_ensemble_coeff": -0.1, "lighting": "wrist", "platform_surface": True, "aux_line_weight": 0.3}
CPU_TASK_RECIPES = {"screw": SCREW_CPU_RECIPE, "wipe": WIPE_CPU_RECIPE}


SMALL_MODEL = {"dim_model": 128, "dim_feedforward": 512, "n_encoder_layers": 2, "n_decoder_layers": 1,
               "n_vae_encoder_layers": 2, "chunk_size": 30, "optimizer_lr": 3e-4, "optimizer_lr_backbone": 3e-5}
PAPER_MODEL = {"dim_model": 512, "dim_feedforward": 3200, "n_encoder_layers": 4, "n_decoder_layers": 1,
               "n_vae_encoder_layers": 4, "chunk_size": 60, "optimizer_lr": 1e-5, "optimizer_lr_backbone": 1e-5}
TINY_MODEL = {"dim_model": 32, "dim_feedforward": 64, "n_encoder_layers": 1, "n_decoder_layers": 1,
              "n_vae_encoder_layers": 1, "chunk_size": 5, "optimizer_lr": 1e-4, "optimizer_lr_backbone": 1e-5}

BUDGETS: dict[str, Budget] = {
    "tiny": Budget(2, 2, 2, 1, 32, "floating", TINY_MODEL, episode_length=15, force_episodes=1, eval_batch_size=1,
                   reference_noise=False, edf_steps=2, edf_scenes=2, localizer_frames=12, localizer_steps=2, note="smoke test only: the numbers mean nothing"),
    # Two envs per evaluation (in-process): the policy predicts for both in one call. At batch 1 PyTorch
    # runs 19 of ResNet-18's 20 convolutions on 64x64 images in its slow im2col kernel instead of
    # oneDNN, which made a 300-step ACT episode cost 44 ms per step against 22 ms per env at batch 2
    # (docs/benchmarks.md, "Two envs per evaluation row").
    "small": Budget(30, 1000, 8, 20, 64, "floating", SMALL_MODEL, force_episodes=2, eval_batch_size=2,
                    eval_async_envs=False,
                    reference_noise=False, tables=("benchmark", "extreme"), task_recipes=CPU_TASK_RECIPES,
                    note="the default: the paper's two tables on a 2-core CPU (docs/results.md states its time)"),
    # The second CPU budget of issue #13: the coarse-reference-frame table alone, on small's recipe (same
    # demonstrations and EquiContact training: run both with one --output-dir and medium reuses small's stages).
    "medium": Budget(30, 1000, 8, 20, 64, "floating", SMALL_MODEL, force_episodes=2, eval_batch_size=2,
                     eval_async_envs=False,
                     reference_noise=False, tables=("coarse",), task_recipes=CPU_TASK_RECIPES,
                     note="the coarse-reference-frame table (issue #13) on small's recipe; docs/results.md states its time"),
    "full": Budget(100, 30000, 16, 20, 128, "arm", PAPER_MODEL, force_episodes=5, eval_batch_size=10,
                   note="for a GPU machine (--device cuda): the 7-DoF arm, paper-size transformer"),
}
DEFAULT_BUDGET = "small"
#: The report's tables: the paper's benchmark table, its extreme transformations, the coarse
#: reference frames with and without the wrist localizer (issue #13), and the paper's additional
#: tasks, screwing and wiping, on the moved and extreme platforms (issue #15).
TABLES = ("benchmark", "extreme", "coarse", "tasks")
#: The env tasks a benchmark method can be trained on (``--env.task`` / ``collect --task``) and the
#: prefix of their datasets (``data/<prefix>_world``, ``data/<prefix>_<view>``; "pih" for insertion).
TASK_DATA = {"insert": "pih", "screw": "screw", "wipe": "wipe"}
TASK_NAMES = {"insert": "PiH", "screw": "Screwing", "wipe": "Wiping"}


@dataclass(frozen=True)
class Method:
    """A trained policy: which dataset view, which LeRobot policy type, demonstrations of which task;
    ``localizer_of``: not trained itself but that method's checkpoint with the wrist localizer
    attached (``attach-localizer``)."""

    key: str
    policy_type: str
    view: str  # "ee" | "world_pose" | "world_pose_wrench"
    localizer_of: str | None = None
    task: str = "insert"  # a key of TASK_DATA


METHODS = {
    "act": Method("act", "act", "world_pose"),
    "compact": Method("compact", "act", "world_pose_wrench"),
    "equicontact": Method("equicontact", "gcompact", "ee"),
    "equicontact_wrist": Method("equicontact_wrist", "gcompact", "ee", localizer_of="equicontact"),
    **{f"{kind}_{task}": Method(f"{kind}_{task}", policy, view, task=task) for task in ("screw", "wipe")
       for kind, policy, view in (("equicontact", "gcompact", "ee"), ("compact", "act", "world_pose_wrench"))},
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
    table: str  # one of TABLES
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
_PAPER_NOISY = ("--env.policy_frame=ee", "--env.reference=noisy",
                f"--env.reference_position_noise={PAPER_POSITION_NOISE}",
                f"--env.reference_rotation_noise_deg={PAPER_ROTATION_NOISE_DEG}")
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
    # Issue #13: coarse reference frames, the same policy without / with the wrist localizer.
    *(Row("equicontact_paper_noise", "EquiContact (ground truth + paper's noise)", "equicontact", _EQ_OBS, _EQ_ACT,
          s, _PAPER_NOISY, "coarse", "-") for s in ("flat_ood", "tilted_30")),
    *(Row("equicontact_wrist_paper_noise", "EquiContact + wrist localizer (ground truth + paper's noise)",
          "equicontact_wrist", _EQ_OBS, _EQ_ACT, s, _PAPER_NOISY, "coarse",
          "20 / 20 (Diff-EDF)" if s == "flat_ood" else "19 / 20 (Diff-EDF)" if s == "tilted_30" else "-")
      for s in ("flat_ood", "tilted_30", "y45", "x90", "x135")),
    *(Row("equicontact_wrist_gt", "EquiContact + wrist localizer (exact ground truth)", "equicontact_wrist", _EQ_OBS,
          _EQ_ACT, s, _GT, "coarse", "-") for s in ("flat_ood", "tilted_30", "y45", "x90", "x135")),
    *(Row("equicontact_wrist_registration", "EquiContact + wrist localizer (point-cloud registration, full pipeline)",
          "equicontact_wrist", _EQ_OBS, _EQ_ACT, s, _REGISTRATION, "coarse", "-") for s in ("flat_ood", "tilted_30")),
    *(Row("equicontact_wrist_diffedf", "EquiContact + wrist localizer (Diff-EDF, full pipeline)", "equicontact_wrist",
          _EQ_OBS, _EQ_ACT, s, _DIFFEDF, "coarse", "20 / 20" if s == "flat_ood" else "19 / 20") for s in ("flat_ood", "tilted_30")),
)

# Issue #15: screwing and wiping (the paper's Tables "additional tasks" and "extreme transformations",
# ground-truth reference frames), with a CompACT row per task on the training pose and off it.
_PAPER_TASKS = {"screw": {"flat_ood": "10 / 10", "tilted_30": "9 / 10", "y45": "4 / 10", "x90": "0 / 10", "x135": "2 / 10"},
                "wipe": {"flat_ood": "10 / 10", "tilted_30": "10 / 10", "y45": "10 / 10", "x90": "0 / 5", "x135": "0 / 5"}}
ROWS += tuple(
    row for task in ("screw", "wipe") for row in (
        *(Row(f"compact_{task}", f"CompACT ({TASK_NAMES[task]})", f"compact_{task}", "[World Pose, FT]", "[World Pose, Gains]",
              s, ("--env.policy_frame=world_wrench", f"--env.task={task}"), "tasks", "-") for s in ("flat_in_dist", "flat_ood")),
        *(Row(f"equicontact_{task}", f"EquiContact ({TASK_NAMES[task]}, exact ground truth)", f"equicontact_{task}", _EQ_OBS,
              _EQ_ACT, s, (*_GT, f"--env.task={task}"), "tasks", p) for s, p in _PAPER_TASKS[task].items()),
    )
)

#: The rows whose reference frames come from a Diff-EDF checkpoint that ``train-edf`` trains in the run,
#: and which one: "budget" (``Budget.edf_scenes`` scenes) or "paper" (the paper's 20 demonstrations,
#: 10 flat + 10 tilted: a coarse estimator, the case the wrist localizer is for; issue #13).
DIFFEDF_ROWS = {"equicontact_diffedf": "budget", "equicontact_wrist_diffedf": "paper"}
PAPER_EDF_SCENES = 20

#: Force-profile rollouts (paper Fig. force-profile comparison): key -> (name, method, env flags), on
#: flat_in_dist; each runs when its method is trained in the run.
FORCE_ROWS = {
    "act_w_gac": ("ACT w/ GAC", "act", {"controller": "gac", "action_type": "pose"}),
    "compact": ("CompACT", "compact", {"policy_frame": "world_wrench"}),
    "equicontact_gt": ("EquiContact", "equicontact", {"policy_frame": "ee", "reference": "ground_truth"}),
    # issue #15: the wiping policy's pad force (EE-frame z = the board's normal while the pad is flat on it)
    "equicontact_wipe": ("EquiContact (Wiping)", "equicontact_wipe",
                         {"policy_frame": "ee", "reference": "ground_truth", "task": "wipe"}),
}


def select_rows(ids: list[str] | None, budget: Budget | None = None, tables: list[str] | None = None) -> list[Row]:
    """The rows named ``key:scenario``; when ``ids`` is None, the rows of ``tables``, else of
    ``budget.tables`` (every row without either). Unknown ids or tables are an error."""
    if not ids:
        if tables:
            unknown = [t for t in tables if t not in TABLES]
            if unknown:
                raise UserError(f"benchmark: --tables: unknown table(s) {unknown}; choose from {list(TABLES)}.")
        wanted = tables or (budget.tables if budget is not None else TABLES)
        return [r for r in ROWS if r.table in wanted]
    known = {r.id: r for r in ROWS}
    unknown = [i for i in ids if i not in known]
    if unknown:
        raise UserError(f"benchmark: --rows: unknown row(s) {unknown}; choose from {sorted(known)}.")
    return [known[i] for i in ids]
