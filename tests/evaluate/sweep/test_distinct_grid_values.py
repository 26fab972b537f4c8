"""A sweep grid names each of its values once, in every axis and in each fault type's magnitudes: a repeated
value would count the same flights twice (intervals too narrow)."""

from __future__ import annotations

import tomllib

import pytest
from fakesim import SPEC

import lpvjax.evaluate as sweep
from lpvjax.errors import ConfigError


def _spec(text):
    return sweep.parse_spec(tomllib.loads(text), text, "spec.toml")


BY_TYPE = 'fault_type = ["bias", "drift"]\nmagnitude_by_type = {{ drift = {drift} }}\n'


@pytest.mark.parametrize("drift", ["[0.05, 0.2, 0.2]", "[1, 1.0]"])
def test_a_value_repeated_in_magnitude_by_type_is_refused_with_its_line(drift):
    text = SPEC.replace("onset = [10.0]", "onset = [10.0]\n" + BY_TYPE.format(drift=drift))
    line = text.splitlines().index(f"magnitude_by_type = {{ drift = {drift} }}") + 1
    with pytest.raises(
        ConfigError, match=rf"^spec.toml:{line}: \[grid\] magnitude_by_type: drift = .* appears twice"
    ):
        _spec(text)


def test_distinct_magnitudes_by_type_are_accepted():
    text = SPEC.replace("onset = [10.0]", "onset = [10.0]\n" + BY_TYPE.format(drift="[0.05, 0.2]"))
    assert _spec(text).grid["magnitude_by_type"] == {"drift": [0.05, 0.2]}
