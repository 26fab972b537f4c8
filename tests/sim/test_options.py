"""Run options: one frozen, validated object (the CLI and the library build it the same way)."""

import dataclasses

import pytest

from lpvjax.errors import ConfigError
from lpvjax.sim import SimOptions


def test_defaults_frozen_and_replace_validates():
    o = SimOptions()
    assert (o.n, o.seed, o.chunk, o.persistence, o.dtype, o.layout, o.devices, o.collapse) == (
        1000,
        0,
        1024,
        1,
        "float64",
        "fused",
        None,
        True,
    )
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.n = 5
    assert o.replace(n=7).n == 7 and o.n == 1000
    with pytest.raises(ConfigError, match="^n: must be an integer >= 1"):
        o.replace(n=0)


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"seed": -1}, "seed"),
        ({"chunk": 1.5}, "chunk"),
        ({"traces": -1}, "traces"),
        ({"dtype": "float16"}, "dtype"),
        ({"layout": "x"}, "layout"),
        ({"devices": 0}, "devices"),
        ({"collapse": 1}, "collapse"),
        ({"horizon": float("inf")}, "horizon"),
        ({"dt": -0.01}, "dt"),
        ({"persistence": True}, "persistence"),
    ],
)
def test_each_field_is_validated(kw, match):
    with pytest.raises(ConfigError, match=match):
        SimOptions(**kw)
