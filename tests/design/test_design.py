"""Design config validation, the design file layout, save/load round trip."""

import copy
import json

import numpy as np
import pytest

from lpvjax.design.file import LAYOUT_VERSION, DesignConfig, load_design
from lpvjax.errors import ConfigError, DesignFileError


def test_required_arrays_and_shapes(default_design):
    a = default_design.arrays
    h, n, p, q, t = 3, 12, 4, 1, 4
    shapes = {
        "observer_N": (h, n, n),
        "observer_Bd": (h, n, q),
        "observer_Cr": (p, n),
        "observer_Dr": (p, q),
        "observer_gamma": (),
        "disk": (2,),
        "incidence": (p, p),
        "controller_Acl": (h, h, n + t, n + t),
        "controller_alpha": (),
        "psi_vertices": (h,),
        "controller_K": (h, 4, n + t),
    }
    for k, s in shapes.items():
        assert a[k].shape == s, k
    for k, dim in enumerate([8, 8, 10, 10]):
        assert a[f"bank{k}_N"].shape == (h, dim, dim)
        assert a[f"bank{k}_Bd"].shape == (h, dim, q)
        assert a[f"bank{k}_Cr"].shape == (p - 1, dim)
        assert a[f"bank{k}_Dr"].shape == (p - 1, q)
        assert a[f"bank{k}_gamma"].shape == ()
    # Bd = T1 R - K Dd and Cr = W C, as documented
    np.testing.assert_allclose(
        a["observer_Bd"][0], a["observer_T1"] @ a["R"][0] - a["observer_K"][0] @ a["Dd"], atol=1e-12
    )
    np.testing.assert_allclose(a["observer_Cr"], a["observer_W"] @ a["C"], atol=1e-14)


def test_metadata_records_config_versions_and_certificates(default_design, design_dir):
    meta = json.loads((__import__("pathlib").Path(design_dir) / "design.json").read_text())
    assert meta["layout_version"] == LAYOUT_VERSION
    assert meta["certificates_ok"] is True
    assert meta["config"]["coordinates"] == "heading"
    assert "lpvjax" in meta["versions"] and "cvxpy" in meta["versions"]
    assert meta["design_hash"] == default_design.hash
    assert meta["gamma"] >= meta["feedthrough_bound"]
    assert all(s["status"] == "optimal" for s in meta["solves"])


def test_roundtrip(default_design, tmp_path):
    copy.copy(default_design).save(tmp_path)  # a copy: the session design keeps its folder
    d2 = load_design(tmp_path)
    assert set(d2.arrays) == set(default_design.arrays)
    for k in d2.arrays:
        np.testing.assert_array_equal(d2.arrays[k], default_design.arrays[k])
    assert d2.hash == default_design.hash


def test_load_errors(tmp_path, default_design):
    with pytest.raises(DesignFileError, match="not found"):
        load_design(tmp_path / "nope")
    copy.copy(default_design).save(tmp_path)  # a copy: the session design keeps its folder
    meta = json.loads((tmp_path / "design.json").read_text())
    meta["layout_version"] = 99
    (tmp_path / "design.json").write_text(json.dumps(meta))
    with pytest.raises(DesignFileError, match="layout_version 99"):
        load_design(tmp_path)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(disk=(0.5, 0.6)), "left half-plane"),
        (dict(disk=(-0.5, -0.1)), "radius must be > 0"),
        (dict(alpha=-1.0), "alpha must be >= 0"),
        (dict(decay=1.5), "decay margin"),
        (dict(ctrl_radius=1.0), "ctrl_radius"),
        (dict(solver="mosek"), "solver"),
        (dict(weighting="diag"), "weighting"),
    ],
)
def test_config_validation(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        DesignConfig(**kwargs)


def test_from_dict_rejects_unknown_keys():
    with pytest.raises(ConfigError, match="unknown keys"):
        DesignConfig.from_dict({"alpha": 1.0, "gama": 2})
    assert DesignConfig.from_dict(DesignConfig().as_dict()) == DesignConfig()
