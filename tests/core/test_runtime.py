"""JAX is configured in one place: importing the package changes nothing; configure() sets x64 and devices."""

import os
import subprocess
import sys

import pytest

from lpvjax.runtime import host_device_flag

TESTS = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _run(code: str) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_ENABLE_X64")}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_import_has_no_side_effects_and_sim_never_imports_cvxpy():
    out = _run(
        "import sys, jax; import lpvjax, lpvjax.sim, lpvjax.design; "
        "print(jax.config.jax_enable_x64, 'cvxpy' in sys.modules)"
    )
    assert out == "False False"


@pytest.mark.slow
def test_configure_sets_x64_and_host_devices():
    out = _run(
        "from lpvjax.runtime import configure; configure(x64=True, host_devices=2); import jax; "
        "print(jax.config.jax_enable_x64, jax.local_device_count())"
    )
    assert out == "True 2"


@pytest.mark.slow
def test_float64_without_x64_is_a_clear_error():
    out = _run(
        "from lpvjax.errors import ConfigError\n"
        f"import sys; sys.path.insert(0, {TESTS!r})\n"
        "from design_stub import stub_design\n"
        "from lpvjax.sim import simulate\n"
        "try:\n    simulate(stub_design(), 'fault-free', n=1, horizon=1.0, eval_start=0.5)\n"
        "except ConfigError as e:\n    print(e)\n"
    )
    assert "float64 needs JAX's 64-bit mode" in out


def test_host_device_flag_replaces_an_earlier_count(monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", "--foo --xla_force_host_platform_device_count=4")
    host_device_flag(2)
    assert os.environ["XLA_FLAGS"] == "--foo --xla_force_host_platform_device_count=2"
    host_device_flag(1)
    assert os.environ["XLA_FLAGS"] == "--foo --xla_force_host_platform_device_count=1"


@pytest.mark.slow
def test_configure_defaults_to_one_host_device_per_core():
    out = _run(
        "from lpvjax.runtime import configure, cpu_cores; configure(); import jax; "
        "print(jax.local_device_count() == cpu_cores())"
    )
    assert out == "True"
