"""The report's study sections on constructed decided tables."""

from types import SimpleNamespace

import pandas as pd

from lpvjax.evaluate.report.studies import rules_section


def test_rules_compared_divides_by_the_evaluable_flights():
    # 10 valid flights, 1 pre-alarmed; 8 of the 9 evaluable correctly isolated by both rules
    rows = [
        dict(
            fault_sensor=0,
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
    assert "| x | 0.5 | 0.889 | earliest | 0.889 | 0 | 0 | 1 | 9 |" in text
    assert "`directional` 88.9 %" in text and "not pre-alarmed" in text
