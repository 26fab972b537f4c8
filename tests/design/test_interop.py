"""python-control interop: export as named StateSpace systems, import observers/bank/controller designed elsewhere."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

control = pytest.importorskip("control")

from lpvjax.design.certificates import verify_arrays  # noqa: E402
from lpvjax.design.control_export import (
    bank_models,
    bank_systems,
    closed_loop_systems,
    controller_systems,  # noqa: E402
    load_systems,
    observer_systems,
    plant_systems,
    save_systems,
    to_control,
)
from lpvjax.design.control_import import from_control, import_file  # noqa: E402
from lpvjax.design.control_names import DESIGN_STATE_NAMES  # noqa: E402
from lpvjax.design.file import load_design  # noqa: E402
from lpvjax.errors import CertificateError, ConfigError  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "luenberger_observer.py"
NAN_WHEN_IMPORTED = {"observer_gamma", "observer_P", "controller_X", "controller_gamma"}


@pytest.fixture(scope="module")
def systems(default_design):
    return to_control(default_design)


@pytest.fixture(scope="module")
def round_trip(default_design, systems):
    h = default_design.arrays["A"].shape[0]
    p = default_design.n_sensors
    return from_control(
        default_design,
        observer=[systems[f"observer_v{i}"] for i in range(h)],
        bank=[[systems[f"bank{k}_v{i}"] for i in range(h)] for k in range(p)],
        controller=[systems[f"controller_v{i}"] for i in range(h)],
    )


def _dense(v):
    return np.asarray(v, float)


def test_state_names_match_the_lpv_module():
    from lpvjax.design.lpv import DESIGN_STATE_NAMES as LPV

    assert DESIGN_STATE_NAMES == {k: tuple(v) for k, v in LPV.items()}


def test_exported_systems_are_named(default_design, systems):
    s = systems["observer_v0"]
    assert s.input_labels == ["mu_u1", "mu_vx", "mu_vy", "mu_u4", "y_x", "y_y", "y_z", "y_psi"]
    assert s.output_labels[:4] == ["xhat_x", "xhat_y", "xhat_z", "xhat_psi"] and s.noutputs == 12
    assert systems["plant_v0"].input_labels[-1] == "d" and systems["plant_v0"].state_labels[4] == "tau_x"
    b = systems["bank2_v1"]  # without z
    assert b.input_labels[4:] == ["y_x", "y_y", "y_psi"]
    assert (
        b.output_labels[:3] == ["r2_x", "r2_y", "r2_psi"]
        and b.nstates == default_design.arrays["bank2_N"].shape[1]
    )
    assert systems["controller_v0"].nstates == 0 and systems["controller_v0"].output_labels[1] == "mu_vx"
    cl = systems["closed_loop_v2"]
    assert cl.input_labels[:5] == ["w_x", "w_y", "w_z", "w_psi", "d"] and cl.input_labels[-1] == "f_psi"
    assert cl.noutputs == 4 + 4 * 3
    assert set(systems) >= {
        f"{part}_v{i}"
        for part in ("plant", "observer", "controller", "closed_loop", "bank0", "bank3_model")
        for i in range(3)
    }


def test_round_trip_gives_back_the_arrays(default_design, round_trip):
    base, new = default_design.arrays, round_trip.arrays
    compared = 0
    for key, v in base.items():
        if key in NAN_WHEN_IMPORTED or key.endswith(("_gamma", "_P")) and key.startswith("bank"):
            assert np.isnan(_dense(new[key])).all(), key  # no LMI bound/matrix is claimed for imported parts
            continue
        assert new[key].shape == v.shape, key
        np.testing.assert_allclose(_dense(new[key]), _dense(v), rtol=0, atol=1e-12, err_msg=key)
        compared += 1
    assert compared > 60
    assert list(new["imported"]) == ["observer", "bank0", "bank1", "bank2", "bank3", "controller"]
    prov = round_trip.meta["provenance"]
    assert prov["source"] == "python-control" and prov["from_base"] == []
    assert prov["base"]["design_hash"] == default_design.hash
    assert "gamma" not in round_trip.meta and round_trip.meta["not_applicable"]["gamma"]


def test_lmi_certificates_are_not_applicable_never_passed(round_trip):
    rep = verify_arrays(round_trip.arrays)
    assert rep.ok, rep.table()
    na = set(rep.not_applicable)
    assert {"observer_hinf", "observer_disk", "controller_alpha", "bank0_hinf", "bank3_disk"} <= na
    assert {"observer_unbiased", "observer_stable", "closed_loop", "controller_blended"} <= {
        c.name for c in rep.checks if c.applicable and c.ok
    }
    recorded = {c["name"]: c for c in round_trip.meta["certificates"]}
    for name in na:
        assert recorded[name]["ok"] is None and recorded[name]["status"] == "not applicable"
    # the measured norm is recorded, next to (not as) a bound
    assert recorded["observer_hinf"]["value"] == pytest.approx(round_trip.meta["hinf_sweep"]["observer"])


def test_observer_frequency_and_step_response_match_the_matrices(default_design, systems):
    a = default_design.arrays
    N, G, L, T2 = a["observer_N"][1], a["observer_G"][1], a["observer_L"][1], a["observer_T2"]
    sys_ = systems["observer_v1"]
    for w in (0.0, 0.3, 2.0, 15.0):
        H = np.linalg.solve(1j * w * np.eye(12) - N, np.hstack([G, L])) + np.hstack([np.zeros((12, 4)), T2])
        np.testing.assert_allclose(sys_(1j * w), H, rtol=1e-10, atol=1e-12)
    # one channel, y_z -> xhat_z, against scipy.signal on the raw matrices
    col, row = 4 + 2, 2
    t = np.linspace(0, 20, 401)
    ref = scipy.signal.StateSpace(N, L[:, [2]], np.eye(12)[[row]], T2[[row]][:, [2]])
    _, y_ref = scipy.signal.step(ref, T=t)
    resp = control.step_response(sys_, T=t, input=col, output=row)
    np.testing.assert_allclose(np.squeeze(resp.outputs), y_ref, atol=1e-8)
    _, H = scipy.signal.freqresp(ref, [0.5])
    assert complex(sys_(0.5j)[row, col]) == pytest.approx(complex(H[0]), rel=1e-10)


def test_bank_member_residual_is_the_design_formula(default_design, systems):
    a = default_design.arrays
    k, i, w = 1, 2, 0.7
    N, G, L, T2, W, C, Q = (a[f"bank{k}_{s}"] for s in ("N", "G", "L", "T2", "W", "C", "Q"))
    X = np.linalg.solve(1j * w * np.eye(N.shape[1]) - N[i], np.hstack([G[i], L[i]]))
    zhat = X + np.hstack([np.zeros((len(T2), 4)), T2])
    y = np.hstack([np.zeros((3, 4)), np.eye(3)])
    H = systems[f"bank{k}_v{i}"](1j * w)
    np.testing.assert_allclose(H[:3], W @ (y - C @ zhat), atol=1e-12)
    np.testing.assert_allclose(H[3:], Q @ zhat, atol=1e-12)
    m = bank_models(default_design, k)[i]
    np.testing.assert_allclose(m.A, Q.T @ a["A"][i] @ Q, atol=1e-15)
    assert m.output_labels == ["y_x", "y_z", "y_psi"]


def test_closed_loop_poles_are_the_certificate_eigenvalues(default_design, systems):
    a = default_design.arrays
    for i in range(a["A"].shape[0]):
        ev = np.sort_complex(np.linalg.eigvals(systems[f"closed_loop_v{i}"].A))
        ref = np.concatenate(
            [np.linalg.eigvals(a["controller_Acl"][i, i]), np.linalg.eigvals(a["observer_N"][i])]
            + [np.linalg.eigvals(a[f"bank{k}_N"][i]) for k in range(4)]
        )
        np.testing.assert_allclose(ev, np.sort_complex(ref), atol=1e-7)


def test_closed_loop_equals_interconnect_of_the_exported_blocks(default_design, systems):
    """The block formulas against python-control's own interconnection of plant, observer, integrator, gain."""
    cl = closed_loop_systems(default_design, bank=False)[0]
    tr = default_design.tracked
    integ = control.ss(
        np.zeros((4, 4)),
        np.hstack([np.eye(4), -np.eye(4)]),
        np.eye(4),
        np.zeros((4, 8)),
        inputs=[f"w_{s}" for s in tr] + [f"y_{s}" for s in tr],
        outputs=[f"eps_{s}" for s in tr],
        name="integrator",
    )
    ic = control.interconnect(
        [systems["plant_v0"], systems["observer_v0"], systems["controller_v0"], integ],
        inplist=[f"w_{s}" for s in tr] + ["d"],
        outlist=[f"y_{s}" for s in tr],
    )
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(ic.A)), np.sort_complex(np.linalg.eigvals(cl.A)), atol=1e-7
    )
    for w in (0.0, 0.4, 3.0):  # w -> tracked outputs (sensors: y = C x + D_d d, the w-channel is C_t x)
        np.testing.assert_allclose(ic(1j * w)[:, :4], cl(1j * w)[:4, :4], rtol=1e-7, atol=1e-9)


def test_save_and_load_systems(default_design, tmp_path):
    s = {
        x.name: x
        for x in plant_systems(default_design)
        + observer_systems(default_design, residual=True)
        + bank_systems(default_design, 0)
        + controller_systems(default_design)
    }
    back = load_systems(save_systems(s, tmp_path / "s.npz"))
    assert set(back) == set(s)
    for name, x in s.items():
        for key in "ABCD":
            np.testing.assert_array_equal(getattr(back[name], key), getattr(x, key))
        assert back[name].input_labels == x.input_labels and back[name].output_labels == x.output_labels
    assert back["observer_v0"].output_labels[-1] == "r_psi"


def test_import_matches_names_and_transforms_coordinates(default_design, systems):
    """A permuted, renamed, re-realized observer imports to the same arrays (the x_hat = z + T2 y form)."""
    o = systems["observer_v0"]
    rng = np.random.default_rng(3)
    Tm = rng.normal(size=(12, 12)) + 4 * np.eye(12)
    Ti = np.linalg.inv(Tm)
    perm_in = [5, 0, 7, 1, 2, 6, 3, 4]
    bare_in = ["u1", "vx", "vy", "u4", "x", "y", "z", "psi"]
    perm_out = rng.permutation(12)
    states = DESIGN_STATE_NAMES["heading"]
    user = control.ss(
        Ti @ o.A @ Tm,
        (Ti @ o.B)[:, perm_in],
        (o.C @ Tm)[perm_out],
        o.D[perm_out][:, perm_in],
        inputs=[bare_in[j] for j in perm_in],
        outputs=[states[j] for j in perm_out],
    )
    new = from_control(default_design, observer=user)
    for key in ("observer_N", "observer_G", "observer_L", "observer_T2", "observer_Bd"):
        np.testing.assert_allclose(new.arrays[key], default_design.arrays[key], atol=1e-9, err_msg=key)
    assert list(new.arrays["imported"]) == ["observer"]
    assert new.meta["provenance"]["from_base"] == ["bank0", "bank1", "bank2", "bank3", "controller"]
    assert new.meta["gamma_c"] == default_design.meta["gamma_c"]  # the controller's LMI number stays


def _luen(A, C, B, poles, Q, names_in, names_out):
    with (
        warnings.catch_warnings()
    ):  # scipy's place_poles robustness iteration (not the placement) stops early
        warnings.filterwarnings("ignore", message="Convergence was not reached")
        L = control.place(A.T, C.T, poles).T
    return control.ss(
        A - L @ C,
        np.hstack([B, L]),
        Q,
        np.zeros((Q.shape[0], B.shape[1] + C.shape[0])),
        inputs=names_in,
        outputs=names_out,
    )


def test_a_luenberger_observer_imports_and_its_checks_apply(default_design, systems):
    pl = systems["plant_v0"]
    obs = _luen(
        pl.A,
        pl.C,
        pl.B[:, :4],
        -np.linspace(1, 2.1, 12),
        np.eye(12),
        pl.input_labels[:4] + pl.output_labels,
        [f"xhat_{s}" for s in pl.state_labels],
    )
    new = from_control(default_design, observer=obs, pole_disk=(-2.0, 1.5))
    a = new.arrays
    np.testing.assert_allclose(
        np.sort(np.linalg.eigvals(a["observer_N"][0]).real), np.linspace(-2.1, -1, 12), atol=1e-6
    )
    assert np.all(a["observer_T2"] == 0)
    rep = verify_arrays(a)
    assert rep.ok and "observer_disk" not in rep.not_applicable  # a declared region is checked
    # the declared region is a real check: one that excludes these poles fails the import
    with pytest.raises(CertificateError, match="observer_disk"):
        from_control(default_design, observer=obs, pole_disk=(-0.5, 0.5))


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda s: control.ss(s.A, s.B[:, :7], s.C, s.D[:, :7]), "has 7 inputs, expected 8"),
        (lambda s: control.ss(s.A[:10, :10], s.B[:10], s.C[:, :10], s.D), "matrix C is 12x10"),
        (lambda s: control.ss(s.A, s.B, s.C, s.D, 0.01), "discrete-time"),
        (lambda s: control.tf([1], [1, 1]), "TransferFunction"),
        (
            lambda s: control.ss(
                s.A,
                s.B,
                s.C,
                s.D,
                inputs=["mu_u1", "mu_vx", "mu_vy", "mu_u4", "y_x", "y_y", "y_z", "y_theta"],
            ),
            r"unknown inputs \['y_theta'\]",
        ),
        (lambda s: control.ss(s.A, s.B, s.C, s.D + np.eye(12, 8)), "feedthrough from mu"),
        (lambda s: control.ss(s.A, s.B, 0 * s.C, s.D), "singular"),
        (lambda s: [s, s], "got 2 systems, the base design has 3 vertices"),
        (lambda s: "observer", "expected a control.StateSpace, got str"),
    ],
)
def test_import_errors_name_the_system_and_matrix(default_design, systems, make, match):
    with pytest.raises(ConfigError, match=match) as exc:
        from_control(default_design, observer=make(systems["observer_v0"]))
    assert "\n" not in str(exc.value) and "observer" in str(exc.value)


@pytest.mark.slow
def test_import_refuses_unstable_biased_or_mismatched_parts(default_design, systems):
    o = systems["observer_v0"]
    with pytest.raises(CertificateError, match="observer_stable"):
        from_control(default_design, observer=control.ss(o.A + 0.5 * np.eye(12), o.B, o.C, o.D))
    with pytest.raises(
        CertificateError, match="observer_unbiased"
    ):  # B from mu not T1 B: biased by the input
        B = o.B.copy()
        B[:, 0] *= 1.1
        from_control(default_design, observer=control.ss(o.A, B, o.C, o.D))
    T2 = control.ss(o.A, o.B, o.C, o.D + np.hstack([np.zeros((12, 4)), 1e-3 * np.ones((12, 4))]))
    with pytest.raises(ConfigError, match="T2"):
        from_control(default_design, observer=[o, o, T2])
    c = systems["controller_v0"]
    with pytest.raises(ConfigError, match="controller .*has 1 states"):
        from_control(default_design, controller=control.ss([[-1.0]], np.ones((1, 16)), np.ones((4, 1)), c.D))
    with pytest.raises(ConfigError, match=r"controller \(vertex 0\): has 15 inputs, expected 16"):
        from_control(default_design, controller=c.D[:, :15])
    with pytest.raises(ConfigError, match=r"controller \(vertex 1\): has 3 outputs, expected 4"):
        from_control(default_design, controller=[c.D, c.D[:3], c.D])
    with pytest.raises(CertificateError, match="controller_blended|closed_loop"):
        from_control(default_design, controller=-c.D)
    with pytest.raises(ConfigError, match="bank: unknown member 'theta'"):
        from_control(default_design, bank={"theta": systems["bank0_v0"]})
    b = systems["bank0_v0"]
    with pytest.raises(ConfigError, match=r"bank member 1 .*unknown inputs \['y_y'\]"):  # member 1 reads no y
        from_control(default_design, bank={"y": b})
    with pytest.raises(ConfigError, match="nothing to import"):
        from_control(default_design)


def test_missing_python_control_is_one_line(default_design, monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)  # import control -> ImportError
    with pytest.raises(ConfigError, match=r"pip install 'lpvjax\[control\]'"):
        from_control(default_design, controller=np.zeros((4, 16)))
    with pytest.raises(ConfigError, match=r"pip install 'lpvjax\[control\]'"):
        to_control(default_design)


@pytest.mark.slow
def test_import_file_contract(default_design, tmp_path):
    d = import_file(EXAMPLE, default_design)
    assert list(d.arrays["imported"]) == ["observer", "bank0", "bank1", "bank2", "bank3"]
    prov = d.meta["provenance"]
    assert (
        prov["file"] == str(EXAMPLE)
        and prov["entry"] == "systems(base)"
        and prov["from_base"] == ["controller"]
    )
    assert np.array_equal(d.arrays["incidence"], 1 - np.eye(4))  # Table 2's structure, recomputed
    assert all(b["gamma"] is None and b["imported"] for b in d.meta["bank"])
    bad = tmp_path / "bad.py"
    bad.write_text("def systems(base):\n    return [1]\n")
    with pytest.raises(ConfigError, match="returned list, expected a dict"):
        import_file(bad, default_design)
    bad.write_text("def systems(base):\n    raise RuntimeError('boom')\n")
    with pytest.raises(ConfigError, match="bad.py raised RuntimeError: boom"):
        import_file(bad, default_design)
    var = tmp_path / "var.py"
    var.write_text(
        "import numpy as np\nfrom lpvjax.design import load_design\n"
        f"controller = load_design({str(Path(default_design.path))!r}).arrays['controller_K']\n"
    )
    d = import_file(var, default_design)
    assert d.meta["provenance"]["entry"] == "module variables" and list(d.arrays["imported"]) == [
        "controller"
    ]


@pytest.mark.slow
def test_cli_export_and_import(default_design, design_dir, tmp_path, capsys):
    from lpvjax.cli.main import main

    f = tmp_path / "sys.npz"
    assert main(["export-control", "--design", design_dir, "--out", str(f)]) == 0
    assert "closed_loop_v2" in load_systems(f)
    assert main(["export-control", "--design", design_dir, "--out", str(f)]) == 2  # exists, no --force
    out = tmp_path / "imp"
    code = main(["import-control", str(EXAMPLE), "--base", design_dir, "--out", str(out), "-q"])
    assert code == 0
    o = capsys.readouterr().out
    assert "imported observer, bank0" in o and "not applicable" in o
    d = load_design(out)
    assert d.meta["provenance"]["base"]["design_hash"] == default_design.hash
    assert main(["verify", str(out)]) == 0 and "not applicable" in capsys.readouterr().out
    assert main(["import-control", str(EXAMPLE), "--base", design_dir, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--force" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_tiny_simulation_with_imported_designs(default_design, round_trip):
    from lpvjax.sim import Scenario, simulate

    sc = Scenario.from_dict(
        {
            "horizon": 2.0,
            "eval_start": 0.5,
            "faults": [{"type": "bias", "sensor": "y", "onset": 1.0, "magnitude": 0.5}],
        }
    )
    base = simulate(default_design, sc, n=4, seed=0)
    rt = simulate(round_trip, sc, n=4, seed=0)
    np.testing.assert_allclose(rt.peaks.peak_post, base.peaks.peak_post, rtol=1e-9)
    np.testing.assert_allclose(rt.tracking.rmse_pre, base.tracking.rmse_pre, rtol=1e-9)
    luen = simulate(import_file(EXAMPLE, default_design), sc, n=4, seed=0)
    assert (luen.table["status"] == "ok").all()
    assert not np.allclose(luen.peaks.peak_post, base.peaks.peak_post)  # another observer, other residuals
    assert luen.meta["design_hash"] != base.meta["design_hash"]
