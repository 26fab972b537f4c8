"""The design-comparison section of the sweep report (pieces that the sweep tests do not reach)."""

import numpy as np

from lpvjax.evaluate.report.designs import _holm, design_section, insert_section


def test_holm_adjustment():
    p = np.array([0.01, 0.04, np.nan, 0.03, 0.5])
    # sorted 0.01, 0.03, 0.04, 0.5 (m = 4): 0.04, 0.09, max(0.09, 0.08) = 0.09, max(0.09, 0.5) = 0.5
    assert np.allclose(_holm(p), [0.04, 0.09, np.nan, 0.09, 0.5], equal_nan=True)
    assert np.allclose(_holm(np.array([0.6, 0.7])), [1.0, 1.0])


def test_section_goes_before_the_designs_heading():
    text = "# R\n\n## Key results\n\nx\n\n## Designs\n\n- a\n"
    out = insert_section(text, ["## Which design isolates best at 1 % FAR\n", "table"])
    assert out.index("## Which design") < out.index("## Designs") and out.count("## Designs\n") == 1
    assert insert_section(text, []) == text
    assert insert_section("# R\n", ["## S\n"]).endswith("## S\n\n")


def test_no_section_for_one_design():
    class Run:
        designs = {"only": object()}
        design_records = {"only": {"name": "only", "status": "ok"}}

    assert design_section(Run(), ["x"], None) == ([], {})
