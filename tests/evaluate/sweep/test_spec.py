"""Sweep specs (lpvjax.evaluate.sweep.spec): per-fault-type magnitudes and the built-in default."""

import tomllib

import pytest

from lpvjax.errors import ConfigError
from lpvjax.evaluate.sweep.spec import default_spec, expand, parse_spec

BASE = """\
[sweep]
name = "t"
n = 8
[fault]
frequency = 0.5
[grid]
magnitude = [0.1, 0.5]
onset = [20.0]
"""


def _spec(extra: str):
    text = BASE + extra
    return parse_spec(tomllib.loads(text), text, "spec.toml")


def test_magnitude_by_type_gives_each_type_its_magnitudes():
    s = _spec(
        "magnitude_by_type = { drift = [0.05, 0.2], stuck = [0.0] }\n"
        'fault_type = ["bias", "drift", "stuck", "sinusoid"]\nsensor = ["x", "psi"]\n'
    )
    pts = [p for p in expand(s, ["x", "y", "z", "psi"], ["A"]) if p.fault_sensor >= 0]
    got = {}
    for p in pts:
        got.setdefault(p.fault_type, set()).add(p.magnitude)
    assert got == {"bias": {0.1, 0.5}, "drift": {0.05, 0.2}, "stuck": {0.0}, "sinusoid": {0.1, 0.5}}
    assert len(pts) == (2 + 2 + 1 + 2) * 2
    # the drift points are those of a spec of drifts alone with those magnitudes (same order)
    alone = BASE.replace("[0.1, 0.5]", "[0.05, 0.2]") + 'fault_type = ["drift"]\nsensor = ["x", "psi"]\n'
    want = [
        p
        for p in expand(parse_spec(tomllib.loads(alone), alone), ["x", "y", "z", "psi"], ["A"])
        if p.fault_sensor >= 0
    ]
    assert [p for p in pts if p.fault_type == "drift"] == want


def test_a_spec_without_magnitude_by_type_keeps_its_hash():
    a = _spec('fault_type = ["bias"]\n')
    assert "magnitude_by_type" not in a.grid and "magnitude_by_type" not in str(a.config())


@pytest.mark.parametrize(
    "extra,needle",
    [
        (
            'magnitude_by_type = { drift = [0.05] }\nfault_type = ["bias"]\n',
            "'drift' is not in the grid's fault_type",
        ),
        (
            'magnitude_by_type = { drift = [] }\nfault_type = ["drift"]\n',
            "drift = \\[\\]: give a non-empty list",
        ),
        (
            'magnitude_by_type = { drift = ["a"] }\nfault_type = ["drift"]\n',
            "give a non-empty list of finite numbers",
        ),
        (
            'magnitude_by_type = { stuck = [0.0, 1.0] }\nfault_type = ["stuck"]\n',
            "a stuck fault has no magnitude",
        ),
        ('magnitude_by_type = { gain = [-2.0] }\nfault_type = ["gain"]\n', "a gain fault reads"),
    ],
)
def test_magnitude_by_type_errors_name_the_key(extra, needle):
    with pytest.raises(ConfigError, match=r"spec.toml:\d+: \[grid\] magnitude_by_type: .*" + needle):
        _spec(extra)


def test_the_default_sweep_flies_every_fault_type():
    s = default_spec()
    types = {p.fault_type for p in expand(s, ["x", "y", "z", "psi"], ["default"]) if p.fault_sensor >= 0}
    assert types == {"bias", "drift", "stuck", "gain", "sinusoid", "intermittent"}
