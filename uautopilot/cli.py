"""The ``uautopilot`` command line: the one edge of this package that prints.

Subcommands import what they need lazily, so importing this module pulls in no simulator,
MAVLink or rerun code.
"""

from __future__ import annotations

import argparse
import sys


def _cmd_thesis(args: argparse.Namespace) -> int:
    from uautopilot.thesis import collect_rows, format_table

    rows = collect_rows()
    print(format_table(rows))
    return 0 if all(r.ok for r in rows) else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uautopilot",
        description="Offboard autopilot built on U-model control, spoken to over MAVLink.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    thesis = sub.add_parser(
        "thesis", help="reproduce the thesis's numbers and print quantity/thesis/ours/verdict"
    )
    thesis.set_defaults(func=_cmd_thesis)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
