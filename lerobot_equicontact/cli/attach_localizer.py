"""``lerobot-equicontact attach-localizer``: give a trained G-CompACT checkpoint the wrist localizer.

Copies the checkpoint folder (``.../pretrained_model``) to ``--output-dir`` and inserts the
pre-processor step ``equicontact_wrist_reference_refiner`` with the localizer's weights (after
``equicontact/policy_input_check``), replacing one that is there; the network's weights are
unchanged. ``--detach`` removes the step instead. ``config.json`` records the localizer folder in
``wrist_localizer``. The result loads like any checkpoint (``lerobot-eval --policy.path=DIR``).
"""

from __future__ import annotations

import argparse

PREPROCESSOR = "policy_preprocessor"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "attach-localizer",
        help="add (or remove) the wrist-camera reference refiner to a trained G-CompACT checkpoint",
        description=__doc__.split("\n\n", 1)[1],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--policy", required=True, help="G-CompACT checkpoint folder (config.json, model.safetensors, policy_preprocessor.json)")
    p.add_argument("--localizer", default=None, help="localizer folder from `lerobot-equicontact train-localizer`")
    p.add_argument("--output-dir", required=True, help="new checkpoint folder (must not exist)")
    p.add_argument("--detach", action="store_true", help="remove the refiner step instead of adding one")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json
    import shutil
    from pathlib import Path

    from lerobot_equicontact.errors import UserError

    src, out = Path(args.policy).expanduser(), Path(args.output_dir).expanduser()
    if not (src / "config.json").is_file() or not (src / f"{PREPROCESSOR}.json").is_file():
        raise UserError(f"--policy: {src} is not a policy checkpoint folder (no config.json / {PREPROCESSOR}.json); give "
                        "the `pretrained_model` folder of a lerobot-train run.")
    config = json.loads((src / "config.json").read_text())
    if config.get("type") != "gcompact":
        raise UserError(f"--policy: {src} is a {config.get('type')!r} policy; the wrist localizer is for gcompact.")
    if args.detach == bool(args.localizer):
        raise UserError("attach-localizer: give --localizer DIR to attach, or --detach to remove (not both).")
    if out.exists():
        raise UserError(f"--output-dir: {out} exists; choose a new folder (the input checkpoint is never modified).")

    from lerobot.processor import PolicyProcessorPipeline

    import lerobot_equicontact.processors.steps  # noqa: F401  (registers the steps the pipeline names)
    from lerobot_equicontact.datasets.schema import WRIST_CAMERAS
    from lerobot_equicontact.policies.gcompact.processor_gcompact import make_refiner_step
    from lerobot_equicontact.policies.gcompact.refiner import WristReferenceRefinerStep

    step = None
    if not args.detach:
        step = make_refiner_step(args.localizer, config.get("task", "insert"), config.get("cameras", list(WRIST_CAMERAS)))
    pipeline = PolicyProcessorPipeline.from_pretrained(src, config_filename=f"{PREPROCESSOR}.json")
    steps = [s for s in pipeline.steps if not isinstance(s, WristReferenceRefinerStep)]
    if step is not None:
        names = [getattr(type(s), "_registry_name", "") for s in steps]
        at = names.index("equicontact/policy_input_check") + 1 if "equicontact/policy_input_check" in names else 2
        steps.insert(at, step)
    pipeline.steps = steps
    shutil.copytree(src, out, ignore=shutil.ignore_patterns(f"{PREPROCESSOR}*"))
    pipeline.save_pretrained(out, config_filename=f"{PREPROCESSOR}.json")
    config["wrist_localizer"] = None if args.detach else str(Path(args.localizer).expanduser().resolve())
    (out / "config.json").write_text(json.dumps(config, indent=4) + "\n")
    what = "without the wrist refiner" if args.detach else f"with the wrist localizer of {args.localizer}"
    print(f"attach-localizer: wrote {out} ({what})")
    return 0
