"""Shared fixtures: the default design is synthesized once per test session (real LMI solves)."""

from __future__ import annotations

import pytest
from design_stub import real_design, real_design_dir

from lpvjax.runtime import configure

# JAX is configured in one place for the tests too (as the CLI entry point does); two host devices whatever the
# machine, so that every run shards its chunks (the default: all local devices) the same way on any CI machine
TEST_HOST_DEVICES = 2
configure(x64=True, host_devices=TEST_HOST_DEVICES)


@pytest.fixture(scope="session")
def design_dir():
    """Folder holding the default design (``LPVJAX_TEST_DESIGN`` reuses an existing one)."""
    return real_design_dir()


@pytest.fixture(scope="session")
def default_design():
    """The default design, loaded from :func:`design_dir` (the same object every test gets)."""
    return real_design()
