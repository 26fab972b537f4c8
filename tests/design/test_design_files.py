"""A design folder's description (``design.json``) agrees with its arrays (``design.npz``, whose hash is the
design hash): what selects the flights' residual generator cannot be edited outside the hash."""

from __future__ import annotations

import json

import pytest
from fakesim import FakeDesign

from lpvjax.design.file import LAYOUT_VERSION, load_design
from lpvjax.errors import DesignFileError


def test_a_design_json_naming_other_residuals_than_its_arrays_is_refused(tmp_path):
    d = FakeDesign()  # the bank's residuals: no kinematic filter arrays
    d.meta["layout_version"] = LAYOUT_VERSION
    folder = d.save(tmp_path / "d")
    assert load_design(folder).residuals == "paper"
    meta = json.loads((folder / "design.json").read_text())
    meta["residuals"] = "imu"
    (folder / "design.json").write_text(json.dumps(meta))
    with pytest.raises(
        DesignFileError, match=r"design.json: residuals is 'imu' but .*design.npz holds the 'paper'"
    ):
        load_design(folder)


@pytest.mark.slow
def test_an_imu_design_json_edited_to_the_paper_residuals_is_refused(tmp_path):
    from design_stub import imu_design

    folder = imu_design().save(tmp_path / "d")
    assert load_design(folder).residuals == "imu"
    meta = json.loads((folder / "design.json").read_text())
    meta["residuals"] = "paper"
    (folder / "design.json").write_text(json.dumps(meta))
    with pytest.raises(
        DesignFileError, match=r"design.json: residuals is 'paper' but .*design.npz holds the 'imu'"
    ):
        load_design(folder)
