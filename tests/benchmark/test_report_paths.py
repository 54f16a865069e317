"""The benchmark report's "Commands" section holds no machine paths (venv binaries, output directory)."""

import re
import shlex
from pathlib import Path

from lerobot_equicontact.benchmark import runner
from lerobot_equicontact.benchmark.report import portable_command, render
from lerobot_equicontact.cli import benchmark as bench


def _plan(out: Path) -> "bench._Plan":
    budget = bench.BUDGETS["small"]
    return bench._Plan(out=out, budget_name="small", budget=budget, episodes=budget.episodes,
                       train_steps=budget.train_steps, batch_size=budget.batch_size,
                       eval_episodes=budget.eval_episodes, force_episodes=budget.force_episodes,
                       rows=list(bench.ROWS), device="cpu", seed=0, eval_seed=1000, log=out / "logs")


def _commands_section(report: str) -> str:
    return report.split("## Commands", 1)[1]


def test_report_commands_are_relative_to_the_output_dir(tmp_path):
    out = (tmp_path / "bench" / "out").resolve()
    plan = _plan(out)
    # The stages' commands as `benchmark` records them (the stages themselves are skipped: their outputs "exist").
    for d in ["pih_world", *sorted({f"pih_{m.view}" for m in bench.METHODS.values()})]:
        (out / "data" / d / "meta").mkdir(parents=True)
        (out / "data" / d / "meta" / "info.json").write_text("{}")
    plan.commands.append(runner.collect_cmd(plan))  # as run_benchmark lists it before the collect runs
    world = bench._collect(plan)
    views = {k: bench._view(plan, world, m.view) for k, m in bench.METHODS.items()}
    plan.commands += [bench._train_cmd(plan, m, views[k], out / "train" / k) for k, m in bench.METHODS.items()]
    plan.commands.append(bench._train_edf_cmd(plan))
    ckpt = {k: out / "train" / k / "checkpoints" / "last" / "pretrained_model" for k in bench.METHODS}
    plan.commands += [bench._eval_cmd(plan, r, ckpt[r.method], out / "eval" / f"{r.key}__{r.scenario}") for r in plan.rows]
    assert str(out) in " ".join(" ".join(c) for c in plan.commands)  # recorded with absolute paths...

    section = _commands_section(render(plan, [], {}, None, 0.0))
    assert str(tmp_path) not in section and ".venv" not in section  # ...printed without them
    lines = section.split("```bash\n", 1)[1].split("\n```", 1)[0].splitlines()
    assert len(lines) == len(plan.commands)
    for line in lines:
        assert not re.search(r"(^|[\s=:])/", line), line  # no absolute path anywhere, also in --flag=/... or diffedf:/...
        assert shlex.split(line)[0] in ("lerobot-equicontact", "lerobot-train", "lerobot-eval"), line
    assert lines[0].startswith("lerobot-equicontact collect --output-repo-id local/pih_world --root data/pih_world ")
    assert "--dataset.root=data/pih_ee" in section and "--output_dir=train/equicontact" in section
    assert "--env.reference=diffedf:train/diffedf" in section
    assert "--policy.path=train/act/checkpoints/last/pretrained_model" in section


def test_portable_command_only_rewrites_paths_under_the_output_dir():
    base = Path("/data/run")
    cmd = ["/opt/venv/bin/lerobot-eval", "--output_dir=/data/run/eval/x", "--root", "/data/run", "/data/run2/y", "a b"]
    assert portable_command(cmd, base) == "lerobot-eval --output_dir=eval/x --root . /data/run2/y 'a b'"


def test_report_has_only_the_tables_that_have_rows(tmp_path):
    """A run of the coarse table alone (``--budget medium``) prints no empty "Benchmark Results" table."""
    from lerobot_equicontact.benchmark.report import EvalResult

    plan = _plan((tmp_path / "out").resolve())
    coarse = next(r for r in bench.ROWS if r.table == "coarse")
    benchmark = next(r for r in bench.ROWS if r.table == "benchmark")
    episodes = [{"episode": i, "success": i > 0, "sum_reward": 1.0} for i in range(3)]
    only_coarse = render(plan, [EvalResult(coarse, episodes, 1000)], {}, None, 0.0)
    assert "coarse reference frames" in only_coarse and "| 2 / 3 |" in only_coarse
    assert '## Table "Benchmark Results"' not in only_coarse
    both = render(plan, [EvalResult(benchmark, episodes, 1000), EvalResult(coarse, episodes, 1000)], {}, None, 0.0)
    assert '## Table "Benchmark Results"' in both and "coarse reference frames" in both
