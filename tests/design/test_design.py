"""Design config validation, the design file layout, save/load round trip."""

import copy
import dataclasses
import json
from pathlib import Path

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


def test_parts_are_the_arrays_under_their_file_keys(default_design):
    d, a = default_design, default_design.arrays
    assert d.p == 4 and len(d.bank) == 4 and d.kinematic is None and d.yaw is not None
    assert d.observer.L is a["observer_L"] and d.observer.disk is a["disk"] and d.model.C is a["C"]
    assert d.controller.K is a["controller_K"] and d.yaw.L is a["yaw_L"] and d.incidence is a["incidence"]
    for k, mem in enumerate(d.bank):
        assert mem.N is a[f"bank{k}_N"] and mem.T2 is a[f"bank{k}_T2"] and mem.Q is a[f"bank{k}_Q"]
        assert mem.selection == [j for j in range(4) if j != k] and mem.dim == a[f"bank{k}_N"].shape[1]


def test_save_and_load_round_trip_byte_exact(default_design, tmp_path):
    from lpvjax.design.file import Design

    src = Path(default_design.path) / "design.npz"
    with np.load(src) as z:
        file_keys = list(z.files)
    assert list(default_design.arrays) == file_keys  # the file's key order, as saved
    again = Design.from_arrays(default_design.arrays, default_design.meta)
    assert list(again.arrays) == file_keys and again.extra == {}
    copy.copy(default_design).save(tmp_path)
    assert (tmp_path / "design.npz").read_bytes() == src.read_bytes()
    d2 = load_design(tmp_path)
    assert d2.hash == default_design.hash == json.loads((tmp_path / "design.json").read_text())["design_hash"]
    for mem2, mem in zip(d2.bank, default_design.bank):
        for f in dataclasses.fields(mem):
            np.testing.assert_array_equal(getattr(mem2, f.name), getattr(mem, f.name))


def test_kinematic_filter_round_trips(tmp_path):
    from design_stub import imu_design

    d = imu_design()
    assert d.kinematic is not None and d.residuals == "imu"
    d.save(tmp_path)
    d2 = load_design(tmp_path)
    assert d2.kinematic is not None and list(d2.arrays) == list(d.arrays)
    for f in dataclasses.fields(d.kinematic):
        np.testing.assert_array_equal(getattr(d2.kinematic, f.name), getattr(d.kinematic, f.name))
    assert d2.kinematic.figure_dict() == d.meta["kinematic"]


def test_a_part_missing_an_array_names_it(default_design):
    from lpvjax.design.file import Design

    a = dict(default_design.arrays)
    del a["bank2_L"], a["observer_W"]
    with pytest.raises(DesignFileError, match="lacks arrays observer_W, bank2_L"):
        Design.from_arrays(a, default_design.meta)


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
