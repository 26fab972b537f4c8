"""[designs.<name>] tables of a sweep spec: validation (errors naming the key, line and choices) and the cache key."""

import tomllib

import pytest

from lpvjax.design.file import DesignConfig
from lpvjax.errors import ConfigError
from lpvjax.evaluate.sweep.designs import DESIGN_KEYS, NamedDesign, changed_fields, design_key
from lpvjax.evaluate.sweep.spec import parse_spec

BASE = """\
[sweep]
n = 8
seed = 1

[grid]
magnitude = [0.5]
"""

TWO = (
    BASE
    + """
[designs.nominal]
description = "the default"

[designs.slow]
decay = 0.05
alpha = 1
disk = [-0.6, 0.6]
"""
)


def _parse(text):
    return parse_spec(tomllib.loads(text), text, "spec.toml")


@pytest.mark.slow
def test_named_designs_become_the_design_axis_in_file_order():
    s = _parse(TWO + "\n[designs.fast-ctrl]\nctrl_radius = 20.0\n[designs.fast-ctrl.params]\nmass = 0.8\n")
    assert s.designs == ("nominal", "slow", "fast-ctrl")
    nom, slow, fast = s.named_designs
    assert nom.overrides == {} and nom.description == "the default" and nom.config() == DesignConfig()
    cfg = slow.config()
    assert (cfg.decay, cfg.alpha, cfg.disk) == (0.05, 1.0, (-0.6, 0.6)) and isinstance(cfg.alpha, float)
    assert cfg.weighting == "projector" and cfg.ctrl_radius == 10.0  # the rest: defaults
    assert fast.config().params.mass == 0.8 and fast.config().params.Ix == DesignConfig().params.Ix
    # a design folder is a named design too
    p = _parse(BASE + '[designs.given]\npath = "some/folder"\n[designs.made]\nweighting = "identity"\n')
    assert (
        p.named_designs[0] == NamedDesign("given", {}, "some/folder", "") and p.named_designs[0].key() is None
    )
    # --design replaces them
    o = s.with_overrides(design="other")
    assert o.designs == ("other",) and o.named_designs == ()


@pytest.mark.parametrize(
    "extra,match",
    [
        (
            "[designs.a]\ndecy = 0.1\n",
            r"^spec.toml:9: \[designs.a\] decy: unknown key; allowed: description, path, "
            r"coordinates, .*decay.*weighting.*ctrl_radius.*yaw_disk",
        ),
        ('[designs.a]\ndecay = "fast"\n', r"^spec.toml:9: \[designs.a\] decay: must be a finite number >= 0"),
        (
            '[designs.a]\nweighting = "diag"\n',
            r"^spec.toml:9: \[designs.a\] weighting: must be one of 'projector', "
            r"'identity', got 'diag'",
        ),
        ('[designs.a]\nsolver = "mosek"\n', r"\[designs.a\] solver: must be one of 'clarabel', 'scs'"),
        (
            '[designs.a]\ncoordinates = "body"\n',
            r"\[designs.a\] coordinates: must be one of 'heading', 'paper'",
        ),
        ("[designs.a]\ndecay = -1.0\n", r"^spec.toml:9: \[designs.a\] decay: decay must be >= 0, got -1.0"),
        ("[designs.a]\ndecay = 1.5\n", r"\[designs.a\] decay: decay margin 1.5 excludes the whole disk"),
        ("[designs.a]\nalpha = 12.0\n", r"\[designs.a\]: ctrl_radius \(10.0\) must exceed alpha \(12.0\)"),
        ("[designs.a]\ndisk = [-0.5]\n", r"\[designs.a\] disk: must be \[centre, radius\]"),
        (
            "[designs.a]\ndisk = [0.5, 0.5]\n",
            r"\[designs.a\] disk: disk \(centre 0.5, radius 0.5\) is not in the left",
        ),
        ("[designs.a]\ndecay = nan\n", r"\[designs.a\] decay: must be a finite number"),
        (
            '[designs.a]\nsensors = ["x", "y", "zz"]\n',
            r"\[designs.a\] sensors: must be a non-empty list of state names "
            r"from x, y, z, psi",
        ),
        ('[designs.a]\nsensors = ["x", "y", "z"]\n', r"\[designs.a\] sensors: sensors must include 'psi'"),
        (
            '[designs.a]\nsensors = ["x", "y", "z", "psi", "theta"]\n',
            r"\[designs.a\] sensors: sensors \['theta'\] are "
            r"not design states in heading coordinates",
        ),
        (
            "[designs.a.params]\nmas = 0.8\n",
            r"\[designs.a\] params: must be a table of mass, Ix, Iy, Iz, g, arm",
        ),
        (
            '[designs.a]\npath = "d"\ndecay = 0.1\n',
            r"\[designs.a\] path: a design folder takes no DesignConfig overrides",
        ),
        ('[designs."a b"]\ndecay = 0.1\n', r"\[designs.a b\]: a design name is letters, digits"),
        ("[designs]\n", r"\[designs\]: give at least one design"),
        (
            "[designs.a]\n[designs.b]\ndecay = 0.2\n",
            r"\[designs.b\]: the same configuration as \[designs.a\]",
        ),
        (
            "[designs.a]\ndecay = 0.0\n[designs.b]\ndecay = 0\n",
            r"\[designs.b\]: the same configuration as \[designs.a\]",
        ),
        (
            '[designs.a]\n[designs.b]\ntracked = ["x", "y", "z"]\n',
            r"\[designs.b\] tracked: every design of a sweep must "
            r"have the same tracked",
        ),
        (
            '[design]\npath = "d"\n[designs.a]\n',
            r"\[design\] path: give either \[design\] \(design folders\) or "
            r"\[designs.<name>\] tables, not both",
        ),
    ],
)
@pytest.mark.slow
def test_design_table_errors_name_design_key_line_and_choices(extra, match):
    with pytest.raises(ConfigError, match=match) as exc:
        _parse(BASE + "\n" + extra)
    assert "\n" not in str(exc.value)


def test_kinematic_figures_without_the_imu_residuals_are_refused_at_their_line():
    # a [designs.<name>] table without residuals has the paper's residuals (DesignConfig's default): figures
    # of the kinematic filters would shape nothing
    text = BASE + "\n[designs.a]\ndescription = 'x'\n[designs.a.kinematic]\ntilt_std = 0.01\n"
    with pytest.raises(
        ConfigError, match=r"^spec.toml:\d+: \[designs.a\] kinematic: .*need residuals = 'imu'"
    ):
        _parse(text)


def test_design_cache_key_needs_named_designs():
    with pytest.raises(ConfigError, match=r"\[sweep\] design_cache: applies to \[designs.<name>\] tables"):
        _parse(BASE.replace("seed = 1", 'seed = 1\ndesign_cache = "c"'))
    s = _parse(TWO.replace("seed = 1", 'seed = 1\ndesign_cache = "c"'))
    assert s.design_cache == "c"


def test_every_design_config_field_is_a_key():
    import dataclasses

    assert {f.name for f in dataclasses.fields(DesignConfig)} | {"path", "description"} == set(DESIGN_KEYS)


def test_design_key_is_stable_and_canonical():
    # the key of the default design is fixed: a change here orphans every cache (bump CACHE_VERSION on purpose)
    assert design_key(DesignConfig()) == "9167a1ba7396dab1"
    assert NamedDesign("nominal").key() == design_key(DesignConfig())
    assert design_key(DesignConfig(decay=0)) == design_key(DesignConfig(decay=0.0))
    assert design_key(DesignConfig(disk=[-0.6, 0.6])) == design_key(DesignConfig(disk=(-0.6, 0.6)))
    keys = {
        design_key(c)
        for c in (
            DesignConfig(),
            DesignConfig(decay=0.1),
            DesignConfig(weighting="identity"),
            DesignConfig(alpha=1.0),
            DesignConfig(ctrl_radius=5.0),
            DesignConfig(yaw_disk=(-3.0, 1.0)),
            DesignConfig(solver="scs"),
        )
    }
    assert len(keys) == 7
    # the same key in a fresh interpreter (no dependence on the session, e.g. hash randomization)
    import subprocess
    import sys

    code = (
        "from lpvjax.design.file import DesignConfig; from lpvjax.evaluate.sweep.designs import design_key; "
        "print(design_key(DesignConfig(decay=0.05, weighting='identity')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={**__import__("os").environ, "PYTHONHASHSEED": "123"},
    ).stdout.strip()
    assert out == design_key(DesignConfig(decay=0.05, weighting="identity"))


def test_changed_fields():
    assert changed_fields(DesignConfig().as_dict()) == {}
    assert changed_fields(DesignConfig(decay=0.05, disk=(-0.6, 0.6)).as_dict()) == {
        "decay": 0.05,
        "disk": [-0.6, 0.6],
    }


def test_changed_fields_name_the_residual_generator():
    """The report's "other changes" column shows a design's IMU-driven residuals, and the paper's
    design shows none."""
    from lpvjax.design.file import DesignConfig
    from lpvjax.evaluate.sweep.designs import changed_fields

    assert changed_fields(DesignConfig(residuals="imu").as_dict()) == {"residuals": "imu"}
    assert changed_fields(DesignConfig().as_dict()) == {}
