"""The benchmark's protocol tables (``lerobot_equicontact/benchmark/protocol.py``) are consistent, the
benchmark package stands below the CLI, and its outputs go where the report and the docs say."""

import csv
import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_equicontact.benchmark import protocol
from lerobot_equicontact.benchmark.protocol import BUDGETS, DEFAULT_BUDGET, FORCE_ROWS, METHODS, ROWS, SMALL_MODEL

REPO = Path(__file__).resolve().parents[2]


def test_every_row_names_a_known_method_and_scenario_preset():
    from lerobot_equicontact.envs.presets import PRESETS

    assert ROWS
    for row in ROWS:
        assert row.method in METHODS, row
        assert row.scenario in PRESETS, row
        assert row.scenario in protocol.SCENARIO_NAMES, row  # the report prints its name
        assert row.table in protocol.TABLES, row
        assert row.paper, row  # the paper's number (or "-") sits next to ours
        assert all(f.startswith("--env.") for f in row.env_flags), row
    for row in ROWS:  # a row evaluates its method's task: --env.task only and exactly where the method is not insertion
        task = METHODS[row.method].task
        flags = [f for f in row.env_flags if f.startswith("--env.task=")]
        assert flags == ([] if task == "insert" else [f"--env.task={task}"]), row
        assert (row.table == "tasks") == (task != "insert"), row
    assert len({r.id for r in ROWS}) == len(ROWS), "row ids (key:scenario) must be unique: --rows selects by them"
    assert set(protocol.DIFFEDF_ROWS) <= {r.key for r in ROWS}
    for key, (name, method, overrides) in FORCE_ROWS.items():
        assert key in {r.key for r in ROWS} and method in METHODS and name and isinstance(overrides, dict)
        assert overrides.get("task", "insert") == METHODS[method].task, key  # the env runs the method's own task
    for method in METHODS.values():
        assert method.view in ("ee", "world_pose", "world_pose_wrench") and method.policy_type in ("act", "gcompact")
        assert method.task in protocol.TASK_DATA, method
        if method.localizer_of:  # a checkpoint of a trained gcompact method with the wrist localizer attached
            assert METHODS[method.localizer_of].policy_type == "gcompact" and not METHODS[method.localizer_of].localizer_of


def test_task_recipes_change_only_their_tasks_stages_and_explicit_flags_win(tmp_path, monkeypatch):
    """``Budget.task_recipes`` (screwing's 100 x 3000 under the wrist light, evaluated at -0.1, on the small budget): the
    task's collect, every training on its demonstrations and its rows' evaluations take the recipe;
    the other tasks keep the budget's; an explicit ``--episodes`` / ``--train-steps`` / ``--lighting``
    applies to every task."""
    from lerobot_equicontact.benchmark import runner

    for budget in BUDGETS.values():
        for task, recipe in budget.task_recipes.items():
            assert task in protocol.TASK_DATA and recipe and set(recipe) <= set(protocol.TASK_RECIPE_KEYS)
    assert BUDGETS["small"].task_recipes["screw"] == {"episodes": 100, "train_steps": 3000, "lighting": "wrist",
                                                      "temporal_ensemble_coeff": -0.1, "platform_surface": True}
    assert BUDGETS["small"].task_recipes["wipe"] == {"temporal_ensemble_coeff": -0.1, "lighting": "wrist",
                                                     "platform_surface": True, "aux_line_weight": 0.3}
    b = dataclasses.replace(BUDGETS["small"], task_recipes={"screw": {"episodes": 7, "train_steps": 9, "lighting": "wrist"},
                                                            "wipe": {"temporal_ensemble_coeff": -0.2,
                                                                     "randomize_background": True,
                                                                     "platform_surface": True,
                                                                     "aux_line_weight": 0.5}})
    assert runner.task_recipes(b, episodes=None, train_steps=None, lighting=None) == b.task_recipes
    assert runner.task_recipes(b, episodes=5, train_steps=None, lighting="world") == {
        "screw": {"train_steps": 9},
        "wipe": {"temporal_ensemble_coeff": -0.2, "randomize_background": True, "platform_surface": True,
                 "aux_line_weight": 0.5}}
    plan = runner.Plan(out=tmp_path, budget_name="small", budget=b, episodes=30, train_steps=1000, batch_size=8,
                       eval_episodes=20, force_episodes=0, rows=[], device="cpu", seed=0, eval_seed=1000,
                       log=tmp_path / "logs", task_recipes=runner.task_recipes(b))
    off = {"randomize_background": False, "platform_surface": False, "aux_line_weight": 0.0}
    assert plan.recipe("screw") == {"episodes": 7, "train_steps": 9, "lighting": "wrist", "temporal_ensemble_coeff": 0.01, **off}
    assert plan.recipe("wipe") == {"episodes": 30, "train_steps": 1000, "lighting": "world", "temporal_ensemble_coeff": -0.2,
                                   "randomize_background": True, "platform_surface": True, "aux_line_weight": 0.5}
    assert plan.recipe("insert") == {"episodes": 30, "train_steps": 1000, "lighting": "world", "temporal_ensemble_coeff": 0.01, **off}
    for key, steps in (("equicontact_screw", 9), ("compact_screw", 9), ("equicontact_wipe", 1000), ("equicontact", 1000)):
        cmd = runner.train_cmd(plan, METHODS[key], tmp_path, tmp_path / key)
        assert f"--steps={steps}" in cmd and f"--save_freq={steps}" in cmd, key
        assert "--policy.temporal_ensemble_coeff=0.01" in cmd, key  # training saves the default; evaluation overrides it
    for key in ("equicontact_wipe", "compact_wipe", "equicontact_screw", "equicontact"):  # the line loss: G-CompACT on wiping only
        cmd = runner.train_cmd(plan, METHODS[key], tmp_path, tmp_path / key)
        assert ("--policy.aux_line_weight=0.5" in cmd) == (key == "equicontact_wipe"), key
    for row in ROWS:
        if row.key in ("equicontact_screw", "equicontact_wipe", "equicontact_gt"):
            cmd = runner.eval_cmd(plan, row, tmp_path, tmp_path / "e")
            assert ("--env.lighting=wrist" in cmd) == (row.key == "equicontact_screw"), row.id
            assert ("--policy.temporal_ensemble_coeff=-0.2" in cmd) == (row.key == "equicontact_wipe"), row.id
            assert "--policy.temporal_ensemble_coeff=0.01" not in cmd, row.id
            assert not any("background" in a for a in cmd), row.id  # evaluations keep the fixed table
            assert ("--env.platform_surface=true" in cmd) == (row.key == "equicontact_wipe"), row.id  # part of the scene
            assert "--eval.batch_size=2" in cmd and "--eval.use_async_envs=false" in cmd, row.id  # two envs in-process
    (tmp_path / "data").mkdir()
    calls = []
    monkeypatch.setattr(runner, "stage", lambda plan, name, cmd, fn=None: calls.append(cmd))
    runner.collect(plan, "screw")
    runner.collect(plan, "wipe")
    screw, wipe = calls
    assert screw[screw.index("--episodes") + 1] == "7" and screw[screw.index("--lighting") + 1] == "wrist"
    assert wipe[wipe.index("--episodes") + 1] == "30" and "--lighting" not in wipe
    assert "--randomize-background" in wipe and "--randomize-background" not in screw
    assert "--platform-surface" in wipe and "--platform-surface" not in screw
    assert "--task-labels" in wipe and "--task-labels" not in screw  # the line loss's target
    # a kept wiping dataset without the line (an older collect) is collected again; one with it is reused
    from lerobot_equicontact.datasets.completeness import has_episodes

    world = tmp_path / "data" / "wipe_world"
    (world / "meta").mkdir(parents=True)
    info = {"total_episodes": 30, "features": {"observation.state": {}}}
    (world / "meta" / "info.json").write_text(json.dumps(info))
    assert has_episodes(world, 30) and not has_episodes(world, 30, ("observation.marker_line",))
    calls.clear()
    runner.collect(plan, "wipe")
    assert len(calls) == 1
    (world / "meta").mkdir(parents=True)
    info["features"]["observation.marker_line"] = {}
    (world / "meta" / "info.json").write_text(json.dumps(info))
    calls.clear()
    runner.collect(plan, "wipe")
    assert calls == []


def test_select_rows_keeps_the_order_asked_and_refuses_unknown_ids():
    from lerobot_equicontact.errors import UserError

    assert protocol.select_rows(None) == list(ROWS)
    picked = protocol.select_rows(["compact:flat_ood", "act_wo_gac:flat_in_dist"])
    assert [r.id for r in picked] == ["compact:flat_ood", "act_wo_gac:flat_in_dist"]
    with pytest.raises(UserError, match=r"--rows: unknown row\(s\) \['nope:flat_ood'\]"):
        protocol.select_rows(["nope:flat_ood"])


def test_without_rows_a_budget_runs_the_rows_of_its_tables():
    from lerobot_equicontact.errors import UserError

    """The default ``small`` runs the paper's two tables; ``medium`` issue #13's coarse-frame table
    (the wrist-localizer rows on every pose and their ablation); explicit ``--rows`` ignore the budget."""
    small = protocol.select_rows(None, BUDGETS["small"])
    medium = protocol.select_rows(None, BUDGETS["medium"])
    assert {r.table for r in small} == {"benchmark", "extreme"}
    assert {r.table for r in medium} == {"coarse"} and not set(small) & set(medium)
    poses = {"flat_ood", "tilted_30", "y45", "x90", "x135"}
    for key in ("equicontact_wrist_paper_noise", "equicontact_wrist_gt"):  # the localizer on every unseen pose
        assert {r.scenario for r in medium if r.key == key} == poses
    assert any(not METHODS[r.method].localizer_of for r in medium)  # the ablation: the same policy without it
    assert not any(METHODS[r.method].localizer_of for r in small)  # small trains no localizer
    assert protocol.select_rows(["equicontact_wrist_gt:flat_ood"], BUDGETS["small"])[0].table == "coarse"
    for b in BUDGETS.values():
        assert set(b.tables) <= set(protocol.TABLES) and b.tables
    # --tables picks whole tables whatever the budget; an unknown one is a one-line error
    tasks = protocol.select_rows(None, BUDGETS["small"], ["tasks"])
    assert tasks and {r.table for r in tasks} == {"tasks"} and {METHODS[r.method].task for r in tasks} == {"screw", "wipe"}
    with pytest.raises(UserError, match=r"--tables: unknown table\(s\) \['nope'\]"):
        protocol.select_rows(None, BUDGETS["small"], ["nope"])
    # medium is small's recipe: only the tables and the note differ
    same = {f.name for f in dataclasses.fields(BUDGETS["small"])} - {"tables", "note"}
    assert {k: getattr(BUDGETS["medium"], k) for k in same} == {k: getattr(BUDGETS["small"], k) for k in same}


def test_every_budget_sets_every_field_and_the_same_transformer_fields():
    from lerobot.policies.act.configuration_act import ACTConfig

    from lerobot_equicontact.envs.validation import EMBODIMENTS

    assert DEFAULT_BUDGET in BUDGETS and set(BUDGETS) == {"tiny", "small", "medium", "full"}
    act_fields = {f.name for f in dataclasses.fields(ACTConfig)}
    for name, b in BUDGETS.items():
        for f in dataclasses.fields(b):
            value = getattr(b, f.name)
            if f.name == "episode_length":
                assert value is None or value > 0, name
            elif f.type in ("int", int):
                assert isinstance(value, int) and value > 0, (name, f.name, value)
            else:
                assert value is not None and value != "", (name, f.name)
        assert b.embodiment in EMBODIMENTS, name
        assert b.eval_batch_size <= b.eval_episodes, name
        assert set(b.model) == set(SMALL_MODEL), name  # every method of a budget gets the same transformer
        assert set(b.model) <= act_fields, name  # each is a --policy.<field> of act (and of gcompact)


def test_the_shipped_cpu_config_parses_and_is_the_benchmarks_small_recipe():
    """``lerobot-train --config_path=configs/gcompact_pih.json`` (docs/policy.md): LeRobot's parser
    reads it into a GCompactConfig, with the small budget's transformer and no reference noise
    (the measured CPU recipe, docs/policy.md 'In-simulator results and diagnosis')."""
    import draccus
    from lerobot.configs.train import TrainPipelineConfig

    from lerobot_equicontact.policies.gcompact.configuration_gcompact import GCompactConfig

    path = REPO / "configs" / "gcompact_pih.json"
    cfg = draccus.parse(TrainPipelineConfig, config_path=str(path), args=["--dataset.root=/tmp/converted"])
    assert isinstance(cfg.policy, GCompactConfig) and cfg.dataset.root == "/tmp/converted"
    assert {k: getattr(cfg.policy, k) for k in SMALL_MODEL} == SMALL_MODEL
    assert cfg.policy.reference_noise is BUDGETS["small"].reference_noise is False
    assert cfg.batch_size == BUDGETS["small"].batch_size


def test_the_cli_module_still_exposes_the_protocol_names():
    from lerobot_equicontact.cli import benchmark as cli_benchmark

    for name in ("BUDGETS", "METHODS", "ROWS", "FORCE_ROWS", "SMALL_MODEL", "SCENARIO_NAMES", "Budget", "Row",
                 "DIFFEDF_LIKE_POSITION_NOISE", "DIFFEDF_LIKE_ROTATION_NOISE_DEG", "select_rows"):
        assert getattr(cli_benchmark, name) is getattr(protocol, name), name


_NO_CLI_PROBE = """
import sys
from pathlib import Path

import lerobot_equicontact.benchmark
from lerobot_equicontact.benchmark import force_profile, protocol, report, runner, stages
from lerobot_equicontact.benchmark.report import EvalResult, write_outputs

out = Path(sys.argv[1])
budget = protocol.BUDGETS["tiny"]
plan = runner.Plan(out=out, budget_name="tiny", budget=budget, episodes=2, train_steps=2, batch_size=2,
                   eval_episodes=2, force_episodes=1, rows=protocol.select_rows(["compact:flat_ood"]),
                   device="cpu", seed=0, eval_seed=1000, log=out / "logs")
plan.commands.append(runner.eval_cmd(plan, plan.rows[0], out / "ckpt", out / "eval"))
results = [EvalResult(row=plan.rows[0], episodes=[{"episode": 0, "success": True, "sum_reward": 1.0},
                                                  {"episode": 1, "success": False, "sum_reward": 0.0}], first_seed=1000)]
profiles = {"compact": {"name": "CompACT", "episodes": [{"seed": 1000, "success": True,
                                                          "wrench": [[0, 0, -2.0, 0, 0, 0]] * 5}]}}
write_outputs(plan, results, profiles, Path(sys.argv[2]), Path(sys.argv[3]), total_wall_s=1.0)
cli = sorted(m for m in sys.modules if m == "lerobot_equicontact.cli" or m.startswith("lerobot_equicontact.cli."))
print("CLI=" + ",".join(cli))
"""


@pytest.mark.parametrize("report_where", ["in_results_dir", "elsewhere"])
def test_the_benchmark_package_imports_no_cli_module_and_the_report_links_its_png(tmp_path, report_where):
    """Writing the whole report (protocol -> runner -> report -> force-profile plot) never imports
    ``lerobot_equicontact.cli``: the benchmark package sits below the command. The report's image
    link resolves from wherever the report is written (``--report`` may point outside ``--results-dir``)."""
    results_dir = tmp_path / "results"
    report = results_dir / "results.md" if report_where == "in_results_dir" else tmp_path / "docs" / "results.md"
    env = {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", _NO_CLI_PROBE,
                          str(tmp_path / "out"), str(results_dir), str(report)],
                         capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("CLI=")][-1]
    assert line == "CLI=", line
    with open(results_dir / "per_episode.csv") as f:
        assert [(r["row"], r["seed"], r["success"]) for r in csv.DictReader(f)] == [("compact", "1000", "1"), ("compact", "1001", "0")]
    text = report.read_text()
    links = re.findall(r"!\[z force during contact\]\(([^)]+)\)", text)
    assert len(links) == 1
    assert (report.parent / links[0]).resolve() == (results_dir / "force_profile.png").resolve()
    assert (results_dir / "force_profile.png").stat().st_size > 1000
    assert "| CompACT | [World Pose, FT] | [World Pose, Gains] | Flat platform (OOD) | 1 / 2 | 0 / 10 |" in text


def test_the_default_results_dir_is_the_repositorys_results_folder():
    """``--results-dir`` defaults to ``results/`` (the report in it), where the repository keeps the
    published run's outputs; docs/results.md's figure and the CSVs it cites are there."""
    from lerobot_equicontact.benchmark.runner import DEFAULT_RESULTS_DIR, REPORT_NAME
    from lerobot_equicontact.cli.main import build_parser

    args = build_parser().parse_args(["benchmark"])
    assert args.results_dir == DEFAULT_RESULTS_DIR == Path("results") and args.report is None and REPORT_NAME == "results.md"
    assert not (REPO / "benchmarks").exists(), "the speed scripts live in perf/, the benchmark's outputs in results/"
    doc = (REPO / "docs" / "results.md").read_text()
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", doc):
        assert (REPO / "docs" / link).is_file(), link
    for cited in re.findall(r"`(results/[\w./]+)`", doc):
        assert (REPO / cited).exists(), cited
    with open(REPO / DEFAULT_RESULTS_DIR / "per_episode.csv") as f:
        rows = list(csv.DictReader(f))
    known = {(r.key, r.scenario) for r in ROWS}
    assert rows and {(r["row"], r["scenario"]) for r in rows} <= known


def test_a_resumed_run_reuses_a_stage_only_if_its_command_is_the_same(tmp_path, monkeypatch):
    """A kept training is reused when its stamp holds the same command (or when it has no stamp: outputs
    of before the stamp); a training by another command (e.g. an older recipe) runs again, and an
    evaluation of an older checkpoint runs again."""
    from lerobot_equicontact.benchmark import runner

    b = BUDGETS["small"]
    plan = runner.Plan(out=tmp_path, budget_name="small", budget=b, episodes=30, train_steps=1000, batch_size=8,
                       eval_episodes=20, force_episodes=0, rows=[], device="cpu", seed=0, eval_seed=1000,
                       log=tmp_path / "logs", task_recipes=runner.task_recipes(b))
    calls = []

    def fake_stage(plan, name, cmd, fn=None):
        calls.append(name)
        if name.startswith("train"):
            ckpt = tmp_path / "train" / "equicontact_wipe" / "checkpoints" / "last" / "pretrained_model"
            ckpt.mkdir(parents=True, exist_ok=True)
            (ckpt / "model.safetensors").write_bytes(os.urandom(8))
        else:
            d = Path(cmd[-1].split("=", 1)[1])
            d.mkdir(parents=True, exist_ok=True)
            (d / "eval_info.json").write_text("{}")

    monkeypatch.setattr(runner, "stage", fake_stage)
    method, row = METHODS["equicontact_wipe"], next(r for r in ROWS if r.key == "equicontact_wipe")
    ckpt = runner.train(plan, method, tmp_path)
    runner.evaluate(plan, row, ckpt)
    assert calls == ["train equicontact_wipe", f"eval {row.id}"]
    runner.train(plan, method, tmp_path), runner.evaluate(plan, row, ckpt)  # same commands: both reused
    assert len(calls) == 2
    plan.task_recipes = {"wipe": {**b.task_recipes["wipe"], "aux_line_weight": 0.5}}  # another recipe
    ckpt = runner.train(plan, method, tmp_path)
    assert calls[2:] == ["train equicontact_wipe"]
    runner.evaluate(plan, row, ckpt)  # its checkpoint is not the one it evaluated
    assert calls[3:] == [f"eval {row.id}"]
    (tmp_path / "train" / "equicontact_wipe" / runner.STAMP).unlink()  # an output of before the stamp: kept
    plan.task_recipes = runner.task_recipes(b)
    runner.train(plan, method, tmp_path)
    assert len(calls) == 4


def test_diffedf_trains_beside_the_demonstrations_and_collects_run_side_by_side(tmp_path, monkeypatch):
    """With two jobs, Diff-EDF (which renders its own scenes) starts while the demonstrations are being
    collected, and the tasks' collects run at the same time; trainings wait for the collect."""
    import threading
    import time

    from lerobot_equicontact.benchmark import report, runner

    events, lock = [], threading.Lock()

    def record(name, seconds=0.3):
        with lock:
            events.append((name, "start", time.perf_counter()))
        time.sleep(seconds)
        with lock:
            events.append((name, "end", time.perf_counter()))

    def fake_collect(plan, task="insert"):
        record(f"collect {task}")
        return tmp_path / "data" / task

    monkeypatch.setattr(runner, "collect", fake_collect)
    monkeypatch.setattr(runner, "train_edf", lambda plan, kind="budget": record(f"edf {kind}") or tmp_path / "edf")
    monkeypatch.setattr(runner, "view", lambda plan, world, target, task="insert": world / target)
    monkeypatch.setattr(runner, "train", lambda plan, method, dataset: record(f"train {method.key}", 0.01) or tmp_path / "ckpt")
    monkeypatch.setattr(runner, "evaluate", lambda plan, row, ckpt: tmp_path / "eval")
    monkeypatch.setattr(runner, "read_episodes", lambda d: [])
    monkeypatch.setattr(report, "write_outputs", lambda *a, **k: "")

    def when(name, what):
        return next(t for n, w, t in events if n == name and w == what)

    runner.run_benchmark(tmp_path / "out", "small", rows=["equicontact_diffedf:flat_ood"], force_profile=False,
                         results_dir=tmp_path / "r", jobs=2)
    assert when("edf budget", "start") < when("collect insert", "end")
    assert min(when(n, "start") for n, w, _ in events if n.startswith("train ")) >= when("collect insert", "end")

    events.clear()
    runner.run_benchmark(tmp_path / "out2", "small", tables=["tasks"], force_profile=False,
                         results_dir=tmp_path / "r2", jobs=2)
    assert when("collect wipe", "start") < when("collect screw", "end")
