"""The ``t1taichi`` command line: one module per subcommand.

Each subcommand module defines ``add_parser(subparsers)`` (registering its arguments and
``func``) and a function that returns the exit status.  Expected failures (bad input, a
stopped run) are raised as :class:`t1taichi.errors.UserError` subclasses (or
:class:`t1taichi.config.ConfigError`) and reported here as one line on stderr with exit
status 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from t1taichi.errors import UserError

#: Subcommands and the modules that implement them, in the order ``--help`` shows them.
SUBCOMMANDS = {
    "run": "t1taichi.cli.run_cmd",
    "render": "t1taichi.cli.render_cmd",
    "analyze": "t1taichi.cli.analyze_cmd",
    "sweep": "t1taichi.cli.sweep_cmd",
    "junction": "t1taichi.cli.junction_cmd",
    "info": "t1taichi.cli.info_cmd",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: one line, status 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every subcommand whose module is present."""
    parser = _Parser(prog="t1taichi", description="Vertex model with active junctions "
                     "(Sknepnek et al.) on Taichi.")
    from t1taichi import __version__
    parser.add_argument("--version", action="version", version=f"t1taichi {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for modname in SUBCOMMANDS.values():
        try:
            module = importlib.import_module(modname)
        except ModuleNotFoundError as err:
            if err.name == modname:
                continue
            raise
        module.add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``t1taichi`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except UserError as err:
        print(f"t1taichi {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"t1taichi {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
