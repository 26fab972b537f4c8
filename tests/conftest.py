"""Shared fixtures: the default design is synthesized once per test session (real LMI solves)."""

from __future__ import annotations

import os
import warnings

import pytest

from lpvjax.runtime import configure

# JAX is configured in one place for the tests too (as the CLI entry point does)
configure(x64=True)


@pytest.fixture(scope="session")
def design_dir(tmp_path_factory):
    """Folder holding the default design (``LPVJAX_TEST_DESIGN`` reuses an existing one)."""
    from lpvjax.design import DesignConfig, synthesize

    env = os.environ.get("LPVJAX_TEST_DESIGN")
    if env and os.path.exists(os.path.join(env, "design.npz")):
        return env
    out = tmp_path_factory.mktemp("design")
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Solution may be inaccurate")
        synthesize(DesignConfig()).save(out)
    return str(out)


@pytest.fixture(scope="session")
def default_design(design_dir):
    from lpvjax.design.file import load_design

    return load_design(design_dir)
