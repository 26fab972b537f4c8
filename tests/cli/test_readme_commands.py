"""Every command of the README's commands table runs as written, in the table's order, at small sizes.

Each command is taken from the README itself; only its size options are made smaller (fewer flights, shorter
flights), so a command the README renames, reorders or adds without a size rule here fails this test.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"

#: Per subcommand: option -> the smaller value the test gives it, and options the test adds (small sizes only:
#: fewer or shorter flights; never another scenario, design or output).
SMALLER: dict[str, tuple[dict[str, str], list[str]]] = {
    "design": ({}, []),
    "verify": ({}, []),
    "tune": ({"--n": "120", "--far": "0.05"}, ["--validate-n", "120", "--horizon", "50"]),
    "simulate": ({"--n": "8"}, ["--horizon", "50"]),  # the scenario's second fault starts at 45 s
    "sweep": ({}, ["--n", "8"]),
    "compare": ({}, []),
    "paper": ({}, ["--horizon", "50", "--tune-n", "100", "--signature-n", "4"]),
    "bench": ({"--n": "16"}, ["--horizon", "2", "--eval-start", "1", "--repeat", "1", "--numpy-n", "2"]),
    "export-control": ({}, []),
    "import-control": ({}, []),
}


def readme_commands() -> list[list[str]]:
    """The commands of the README's commands table, in its order, split as a shell would."""
    rows = re.findall(r"^\| `(lpvjax [^`]+)` \|", README.read_text(), flags=re.M)
    return [shlex.split(r) for r in rows]


def smaller(cmd: list[str]) -> list[str]:
    """``cmd`` with its size options made smaller (:data:`SMALLER`)."""
    change, add = SMALLER[cmd[1]]
    out = list(cmd)
    for i, a in enumerate(out[:-1]):
        if a in change:
            out[i + 1] = change[a]
    return out + add


def test_the_commands_table_is_the_one_this_test_runs():
    cmds = readme_commands()
    assert [c[1] for c in cmds] == list(SMALLER), "a README command without a small-size rule here"


@pytest.mark.slow
def test_every_readme_command_runs_as_written_at_small_sizes(tmp_path):
    (tmp_path / "docs").symlink_to(ROOT / "docs")  # the table's example files, as from the repository root
    env = {k: v for k, v in os.environ.items() if k != "LPVJAX_RENDER_WORKERS"}  # as a user runs them
    for cmd in readme_commands():
        args = smaller(cmd)
        if args[1] == "compare":  # "A B": the sweep's run against a copy of it, the pair the order leaves
            shutil.copytree(tmp_path / "results", tmp_path / "results-copy", symlinks=True)
            args = args[:2] + ["results", "results-copy"] + [a for a in args[2:] if a not in ("A", "B")]
        proc = subprocess.run(
            [sys.executable, "-m", *args], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900
        )
        assert proc.returncode == 0, (args, proc.stderr[-2000:])
        assert "Traceback" not in proc.stderr, (args, proc.stderr[-2000:])
    for made in (
        "design/design.json",
        "thr.json",
        "run",
        "results/report.md",
        "paper/signature.md",
        "systems.npz",
        "design-ctl/design.json",
    ):
        assert (tmp_path / made).exists(), made
