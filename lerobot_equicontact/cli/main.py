"""``lerobot-equicontact``: the project's own commands, beside LeRobot's ``lerobot-*`` CLIs.

Each subcommand lives in its own module exposing ``register(subparsers)``; the module is imported
to build the parser, so it must keep heavy imports inside its ``run`` function.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ..errors import USER_ERROR_EXIT, UserError

SUBCOMMAND_MODULES: list[str] = [
    "lerobot_equicontact.cli.info",
    "lerobot_equicontact.cli.convert",
    "lerobot_equicontact.cli.collect",
    "lerobot_equicontact.cli.rollout",
    "lerobot_equicontact.cli.demo",
    "lerobot_equicontact.cli.train_edf",
    "lerobot_equicontact.cli.train_localizer",
    "lerobot_equicontact.cli.attach_localizer",
    "lerobot_equicontact.cli.benchmark",
    "lerobot_equicontact.cli.pick_place",
]

DESCRIPTION = """\
EquiContact for LeRobot: a localized compliant policy (G-CompACT) anchored on a globally
estimated reference frame, executed with geometric admittance control (GAC).

LeRobot's own commands also know our types once this package is installed:
  lerobot-train --policy.type=gcompact ...      lerobot-eval --env.type=equicontact_pih ...
"""


class OneLineErrorParser(argparse.ArgumentParser):
    """argparse with its errors (bad flags, bad values) as one ``error: ...`` line, exit 2."""

    def error(self, message: str):
        self.exit(USER_ERROR_EXIT, f"error: {self.prog}: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineErrorParser(
        prog="lerobot-equicontact",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv  # anywhere on the line, also after the subcommand
    argv = [a for a in argv if a != "--debug"]
    parser = build_parser()
    parser.add_argument("--debug", action="store_true", help="show the full traceback of user errors (any position)")
    args, extra = parser.parse_known_args(argv)
    if getattr(args, "passthrough", False):  # e.g. `rollout`: LeRobot's own flags, parsed by LeRobot's parser
        args.lerobot_args = extra
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except UserError as e:
        if debug:
            raise
        print(f"error: {e}", file=sys.stderr)
        return USER_ERROR_EXIT


if __name__ == "__main__":
    sys.exit(main())
