"""The report's study sections on constructed decided tables."""

from types import SimpleNamespace

import pandas as pd

from lpvjax.evaluate.report.studies import rules_section


def test_rules_compared_divides_by_the_evaluable_flights():
    # 10 valid flights, 1 pre-alarmed; 8 of the 9 evaluable correctly isolated by both rules
    rows = [
        dict(
            fault_sensor=0,
            fault_type="bias",
            magnitude=0.5,
            variant="default",
            status="ok",
            pre_alarmed=i == 0,
            detected=i != 0,
            isolated=0 if 1 <= i <= 8 else 2,
            isolated_earliest=0 if 1 <= i <= 8 else 2,
        )
        for i in range(10)
    ]
    run = SimpleNamespace(decided=pd.DataFrame(rows))
    text = "".join(
        rules_section(run, ["x", "y", "z", "psi"], SimpleNamespace(rules=("directional", "earliest")))
    )
    assert "| bias | x | 0.5 m | 0.889 | earliest | 0.889 | 0 | 0 | 1 | 9 |" in text
    assert "`directional` 88.9 %" in text and "not pre-alarmed" in text


def test_rules_compared_keeps_fault_types_of_different_units_apart():
    """A 0.05 m bias and a 0.05 m/s drift on x are two rows, each with its unit."""
    rows = [
        dict(fault_sensor=0, fault_type=ft, magnitude=0.05, variant="default", status="ok", pre_alarmed=False)
        | dict(detected=True, isolated=0, isolated_earliest=0 if ft == "bias" else 1)
        for ft in ("bias", "drift")
        for _ in range(4)
    ]
    text = "".join(
        rules_section(
            SimpleNamespace(decided=pd.DataFrame(rows)),
            ["x", "y"],
            SimpleNamespace(rules=("directional", "earliest")),
        )
    )
    assert "| bias | x | 0.05 m | 1 | earliest | 1 |" in text
    assert "| drift | x | 0.05 m/s | 1 | earliest | 0 |" in text
