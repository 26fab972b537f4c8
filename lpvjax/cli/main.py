"""Command-line entry point ``lpvjax`` (also ``python -m lpvjax``).

Each subcommand lives in ``lpvjax/cli/<name>.py`` and provides
``add_arguments(parser)`` and ``run(args) -> int``.  The command modules are
light at import (argparse, errors); each ``run`` imports the layer it drives,
so ``--help`` and argument errors never wait for JAX or cvxpy, and
``lpvjax design`` never imports the simulator.  Deliberate errors (:class:`LpvjaxError`)
print one line and exit with code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .. import __version__
from ..errors import LpvjaxError
from ..runtime import configure

COMMANDS: dict[str, tuple[str, str]] = {
    "design": ("lpvjax.cli.design", "synthesize observer, GOS bank and controller; write design.npz/json"),
    "verify": ("lpvjax.cli.verify", "re-check a saved design with the independent certificates"),
    "simulate": ("lpvjax.cli.simulate", "Monte Carlo closed-loop simulation of a scenario"),
    "bench": ("lpvjax.cli.bench", "benchmark the JAX batch against vectorized NumPy"),
    "tune": ("lpvjax.cli.tune", "tune residual thresholds to a false-alarm target"),
    "sweep": ("lpvjax.cli.sweep", "grid of scenarios (fault magnitudes, ...) with a report"),
    "compare": ("lpvjax.cli.compare", "paired statistical comparison of two runs"),
    "paper": ("lpvjax.cli.paper", "reproduce the paper's Figures 4-8"),
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's usage errors: one line, exit 2
        self.exit(2, f"lpvjax: error: {message}\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    parser = _Parser(prog="lpvjax", description=__doc__.splitlines()[0])

    parser.add_argument("--version", action="version", version=f"lpvjax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, (modname, helptext) in COMMANDS.items():
        p = sub.add_parser(name, help=helptext, description=helptext)
        if only is None or only == name:
            try:
                mod = importlib.import_module(modname)
            except ModuleNotFoundError as exc:
                if exc.name == modname:
                    continue  # command not built yet
                raise
            mod.add_arguments(p)
            p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    only = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(only if only in COMMANDS else None)
    args = parser.parse_args(argv)
    if getattr(args, "command", None) is None:
        parser.print_help()
        return 2
    run = getattr(args, "_run", None)
    if run is None:
        print(f"lpvjax: error: command {args.command!r} is not available in this build", file=sys.stderr)
        return 2
    # JAX is configured once, here, before any JAX computation (host devices must be set before it starts)
    configure(x64=True, host_devices=getattr(args, "devices", None))
    try:
        return int(run(args) or 0)
    except LpvjaxError as exc:
        msg = " ".join(str(exc).split())
        print(f"lpvjax: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lpvjax: interrupted; completed chunks/points are kept on disk, re-run to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
