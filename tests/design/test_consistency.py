"""Design-file consistency: shapes against the layout, finiteness, GOS structure, the recorded hash."""

import json
import shutil

import numpy as np
import pytest

from lpvjax.design.certificates import verify_arrays
from lpvjax.design.file import load_design
from lpvjax.design.file.consistency import expected_shapes, inconsistencies
from lpvjax.errors import DesignFileError
from lpvjax.io import file_sha256


def _tampered(design_dir, tmp_path, rehash: bool, **edits):
    """A copy of the design with ``edits`` applied to its arrays; ``rehash``: design.json records the new hash."""
    out = tmp_path / "tampered"
    shutil.copytree(design_dir, out)
    with np.load(out / "design.npz") as z:
        arrays = {k: z[k] for k in z.files}
    for k, f in edits.items():
        arrays[k] = f(np.array(arrays[k], copy=True))
    np.savez(out / "design.npz", **arrays)
    if rehash:
        meta = json.loads((out / "design.json").read_text())
        meta["design_hash"] = file_sha256(out / "design.npz")
        (out / "design.json").write_text(json.dumps(meta))
    return out


def test_the_default_design_is_consistent(default_design):
    assert inconsistencies(default_design.arrays, default_design.meta) == []
    shapes = expected_shapes(default_design.arrays)
    # sizes read from the arrays: 12 states, 4 inputs, 4 sensors, 4 tracked, 3 vertices (heading frame)
    assert shapes["controller_K"] == (3, 4, 16) and shapes["bank0_W"] == (3, 3)
    assert {k: v.shape for k, v in default_design.arrays.items() if k in shapes} == {
        k: shapes[k] for k in default_design.arrays if k in shapes
    }


@pytest.mark.parametrize(
    "key, edit, phrase",
    [
        ("bank0_W", lambda W: W[:1], "bank0_W has shape (1, 3), expected (3, 3)"),
        ("observer_L", lambda L: L[:, :, :3], "observer_L has shape (3, 12, 3)"),
        (
            "controller_K",
            lambda K: np.where(np.arange(K.size).reshape(K.shape) == 0, np.nan, K),
            "controller_K holds 1 non-finite entries",
        ),
        (
            "sensor_idx",
            lambda s: s[[1, 0, 2, 3]],
            "sensor_idx = [1, 0, 2, 3] does not name the design's sensors",
        ),
        ("bank2_sensors", lambda s: s[::-1], "bank2_sensors = [3, 1, 0]"),
        ("incidence", lambda i: np.ones_like(i), "incidence[k, k] = 1 for k = [0, 1, 2, 3]"),
        ("incidence", lambda i: i * 0.5, "values other than 0 and 1"),
    ],
)
def test_each_damage_is_named_by_load_and_verify(design_dir, default_design, tmp_path, key, edit, phrase):
    out = _tampered(design_dir, tmp_path, rehash=True, **{key: edit})
    with pytest.raises(DesignFileError, match=r"design file .*design\.npz: ") as err:
        load_design(out)
    assert phrase in str(err.value) and "\n" not in str(err.value)
    arrays = {k: np.array(v, copy=True) for k, v in default_design.arrays.items()}
    arrays[key] = edit(arrays[key])
    rep = verify_arrays(arrays, default_design.meta)
    assert rep.failed == ["consistency"] and phrase in rep.checks[-1].detail
    assert [c.name for c in rep.checks] == ["layout", "consistency"]  # nothing else runs on such arrays


def test_a_design_json_from_another_save_is_refused(design_dir, tmp_path):
    out = _tampered(design_dir, tmp_path, rehash=False, controller_K=lambda K: 1.01 * K)
    with pytest.raises(DesignFileError, match="records design hash .* but .* hashes to .*not from one save"):
        load_design(out)
    meta = json.loads((out / "design.json").read_text())
    meta["design_hash"] = file_sha256(out / "design.npz")
    (out / "design.json").write_text(json.dumps(meta))
    assert load_design(out).arrays["controller_K"][0, 0, 0] == pytest.approx(
        1.01 * load_design(design_dir).arrays["controller_K"][0, 0, 0], rel=1e-12
    )
