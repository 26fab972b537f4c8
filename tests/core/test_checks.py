"""Shared validators: one integer check and one sensor-name resolver for the whole package."""

import numpy as np
import pytest

from lpvjax.checks import check_int, is_int, sensor_index
from lpvjax.errors import ConfigError

SENSORS = ["x", "y", "z", "psi"]


def test_check_int_accepts_integers_and_rejects_the_rest():
    assert check_int(3, "n") == 3 and check_int(np.int64(0), "seed", 0) == 0
    assert isinstance(check_int(np.int32(5), "n"), int)
    for bad in (0, -1, 1.0, 2.5, True, "3", None, float("nan")):
        with pytest.raises(ConfigError, match=r"^n: must be an integer >= 1"):
            check_int(bad, "n")
    assert not is_int(True) and not is_int(np.bool_(True)) and is_int(np.uint8(1))


def test_sensor_index_by_name_and_index():
    assert [sensor_index(s, SENSORS, "f") for s in ("x", "psi", 1, np.int64(2))] == [0, 3, 1, 2]
    with pytest.raises(ConfigError, match=r"f: the design has no sensor 'w' \(sensors: x, y, z, psi\)"):
        sensor_index("w", SENSORS, "f")
    with pytest.raises(ConfigError, match="sensor index 4 does not exist"):
        sensor_index(4, SENSORS, "f")
    with pytest.raises(ConfigError, match="sensor index -1 does not exist"):
        sensor_index(-1, SENSORS, "f")
    with pytest.raises(ConfigError, match="a sensor is a name"):
        sensor_index(1.5, SENSORS, "f")
