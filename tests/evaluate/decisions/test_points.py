"""A grid point's scenario: faulty points, their split fault-free twins, and tuning points share one shape."""

import math

from lpvjax.evaluate.decisions.points import Point, fault_free, fault_free_twin, point_scenario


def test_faulty_twin_and_tuning_scenarios():
    p = Point(fault_type="drift", fault_sensor=2, magnitude=0.05, onset=25.0, disturbance=0.3)
    sc = point_scenario(p, {"horizon": 40.0, "fault": {"duration": 5.0}})
    (f,) = sc.faults
    assert f.get("type").value == "drift" and f.get("sensor").value == 2 and f.get("end").value == 30.0
    assert sc.amplitude == 0.3 and sc.horizon == 40.0 and math.isinf(sc.split_at)
    twin = point_scenario(fault_free_twin(p), {"horizon": 40.0})
    assert [t.get("type").value for t in twin.faults] == ["none"] and twin.split_at == 25.0
    tune = point_scenario(fault_free(p), {"horizon": 40.0})
    assert [t.get("type").value for t in tune.faults] == ["none"] and math.isinf(tune.split_at)
    assert len(sc.faults) == len(twin.faults) == len(tune.faults) == 1  # one compiled shape for all three
