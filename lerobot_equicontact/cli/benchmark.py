"""``lerobot-equicontact benchmark``: the paper's tables, reproduced in the simulator.

Argument parsing only: the protocol (budgets, methods, rows) is :mod:`lerobot_equicontact.benchmark.protocol`,
its stages (collect, dataset views, train, evaluate, force profiles, report) are
:mod:`lerobot_equicontact.benchmark.runner`; docs/results.md states the measured numbers. Stages whose
outputs exist are skipped (an interrupted run resumes); ``--force`` redoes them.
"""

from __future__ import annotations

# The protocol (budgets, methods, rows) lives in lerobot_equicontact/benchmark/protocol.py, the
# stages in lerobot_equicontact/benchmark/runner.py; this module only parses the flags.

import argparse
from pathlib import Path

from ..benchmark.protocol import (  # noqa: F401  (re-exported: the names this module always had)
    BUDGETS,
    DEFAULT_BUDGET,
    DIFFEDF_LIKE_POSITION_NOISE,
    DIFFEDF_LIKE_ROTATION_NOISE_DEG,
    DIFFEDF_ROWS,
    FORCE_ROWS,
    METHODS,
    PAPER_MODEL,
    ROWS,
    SCENARIO_NAMES,
    SMALL_MODEL,
    TABLES,
    TINY_MODEL,
    Budget,
    Method,
    Row,
    select_rows,
)
from ..benchmark.runner import DEFAULT_OUTPUT_DIR, DEFAULT_RESULTS_DIR, REPORT_NAME, run_benchmark
from ..benchmark.runner import (  # noqa: F401  (the runner's stages under this module's former private names)
    Plan as _Plan,
    collect as _collect,
    eval_cmd as _eval_cmd,
    train_cmd as _train_cmd,
    train_edf_cmd as _train_edf_cmd,
    view as _view,
)
from ..envs.scene import LIGHTINGS
from ._args import positive_int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "benchmark",
        help="reproduce the paper's benchmark tables in simulation (collect -> views -> train x3 -> evaluate -> report)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--output-dir", type=Path, default=DEFAULT_OUTPUT_DIR, help="data, checkpoints, eval outputs")
    p.add_argument("--budget", choices=sorted(BUDGETS), default=DEFAULT_BUDGET,
                   help="small (default: the paper's two tables on a 2-core CPU), medium (the coarse-reference-frame "
                        "table), full (GPU machine), tiny (smoke test); docs/benchmarks.md")
    p.add_argument("--episodes", type=positive_int, default=None, help="override: expert demonstrations")
    p.add_argument("--train-steps", type=positive_int, default=None, help="override: optimisation steps (every method)")
    p.add_argument("--batch-size", type=positive_int, default=None, help="override: training batch size")
    p.add_argument("--eval-episodes", type=positive_int, default=None, help="override: evaluation episodes per row")
    p.add_argument("--force-episodes", type=positive_int, default=None, help="override: force-profile rollouts per method")
    p.add_argument("--embodiment", choices=("floating", "arm"), default=None,
                   help="override: the embodiment of the demonstrations and evaluations (the CPU budgets': floating; "
                        "'arm': the 7-DoF Panda, about 2x slower to simulate)")
    p.add_argument("--lighting", choices=LIGHTINGS, default=None,
                   help="override: the scene's lighting for demonstrations and evaluations (world: a world-fixed light, "
                        "the budgets'; wrist: the light moves with the wrist cameras)")
    p.add_argument("--image-size", type=positive_int, default=None,
                   help="override: the wrist cameras' image side in pixels, for demonstrations and evaluations (the CPU "
                        "budgets': 64; the paper's: 128)")
    p.add_argument("--rows", nargs="+", default=None, metavar="ROW:SCENARIO",
                   help="evaluate only these rows (e.g. compact:flat_ood); default: the rows of the budget's tables ("
                        + ", ".join(f"{n}: {'+'.join(b.tables)}" for n, b in BUDGETS.items()) + "); ids: "
                        + " ".join(r.id for r in ROWS))
    p.add_argument("--tables", nargs="+", default=None, choices=TABLES, metavar="TABLE",
                   help="without --rows: evaluate the rows of these tables instead of the budget's (" + ", ".join(TABLES) + ")")
    p.add_argument("--results-dir", type=Path, default=DEFAULT_RESULTS_DIR,
                   help=f"where the per-episode CSV, the force-profile CSV and PNG go (default {DEFAULT_RESULTS_DIR}/, "
                        "where the repository keeps the published run's)")
    p.add_argument("--report", type=Path, default=None,
                   help=f"markdown report path (default <results-dir>/{REPORT_NAME})")
    p.add_argument("--device", default="cpu", help="torch device for training and evaluation")
    p.add_argument("--seed", type=int, default=0, help="collection and training seed")
    p.add_argument("--eval-seed", type=int, default=1000, help="first evaluation seed, shared by every row")
    p.add_argument("--jobs", type=positive_int, default=2,
                   help="trainings/evaluations run in parallel, one torch thread each (default 2: one per core)")
    p.add_argument("--no-force-profile", action="store_true", help="skip the force-profile rollouts")
    p.add_argument("--force", action="store_true", help="redo stages whose outputs exist")
    p.add_argument("--no-preload", action="store_true",
                   help="run every stage as a fresh subprocess (default: LeRobot's and this plugin's commands run as "
                        "forks of one process that imported LeRobot once, which saves about 7 s of CPU per stage)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    run_benchmark(
        args.output_dir, args.budget, episodes=args.episodes, train_steps=args.train_steps,
        batch_size=args.batch_size, eval_episodes=args.eval_episodes, force_episodes=args.force_episodes,
        rows=args.rows, tables=args.tables, results_dir=args.results_dir, report=args.report, device=args.device, seed=args.seed,
        eval_seed=args.eval_seed, jobs=args.jobs, force_profile=not args.no_force_profile, force=args.force,
        embodiment=args.embodiment, lighting=args.lighting, image_size=args.image_size,
        preload=not args.no_preload,
    )
    return 0
