"""Helpers of the CLI tests: run a command in-process, and the shape of a one-line error."""

from __future__ import annotations

from lpvjax.cli.main import main


def run_cli(args, capsys):
    """``(exit code, stdout, stderr)`` of ``lpvjax ARGS`` run in this process (argparse's exits included)."""
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code, err, *needles):
    """The README's promise: exit 2 and one line ``lpvjax: error: ...`` on stderr naming each of ``needles``."""
    assert code == 2, err
    assert (
        len(err.strip().splitlines()) == 1 and err.startswith("lpvjax: error: ") and "Traceback" not in err
    ), err
    for n in needles:
        assert n in err, err
