"""``lerobot-equicontact info``: versions, and whether LeRobot's discovery finds our types."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "info",
        help="show versions and check that LeRobot's plugin discovery registers our types",
        description="Run LeRobot's own plugin discovery (register_third_party_plugins) and list "
        "the policy, env, processor-step, robot and teleoperator names this package registers.",
    )
    p.set_defaults(func=run)


def registered_names() -> dict[str, list[str]]:
    """Names of ours present in LeRobot's registries after LeRobot's own discovery."""
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.configs import EnvConfig
    from lerobot.processor.pipeline import ProcessorStepRegistry
    from lerobot.robots.config import RobotConfig
    from lerobot.teleoperators.config import TeleoperatorConfig

    def ours(registry: type) -> list[str]:
        return sorted(
            name
            for name, cls in registry._choice_registry.items()
            if cls.__module__.startswith("lerobot_equicontact")
        )

    return {
        "policies": ours(PreTrainedConfig),
        "envs": ours(EnvConfig),
        "robots": ours(RobotConfig),
        "teleoperators": ours(TeleoperatorConfig),
        "processor_steps": sorted(n for n in ProcessorStepRegistry.list() if n.startswith("equicontact/")),
    }


def run(args: argparse.Namespace) -> int:
    import importlib.metadata as md
    import sys

    import lerobot_equicontact

    print(f"lerobot_equicontact {lerobot_equicontact.__version__} (python {sys.version.split()[0]})")
    for dist in ("lerobot", "torch", "mujoco", "gymnasium"):
        try:
            print(f"  {dist:10s} {md.version(dist)}")
        except md.PackageNotFoundError:
            print(f"  {dist:10s} not installed")
    names = registered_names()
    print("Registered through LeRobot's plugin discovery:")
    for kind, items in names.items():
        print(f"  {kind:16s} {', '.join(items) if items else '-'}")
    return 0
