"""The Python API (lpvjax.evaluate.api): the quick start as written, and the command line's decisions."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from cli_util import run_cli

from lpvjax.errors import ConfigError
from lpvjax.evaluate import api

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "quickstart.py"


@pytest.mark.slow
def test_quickstart_gives_rates_with_intervals_and_the_cli_decides_the_same_flights(
    design_dir, tmp_path, capsys
):
    spec = importlib.util.spec_from_file_location("quickstart", EXAMPLE)
    assert spec is not None and spec.loader is not None
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    table = example.main(design_dir, n_tune=500, n_fly=8)
    faulty = table[table["fault_sensor"] >= 0]
    assert len(faulty) and set(faulty["sensor"]) <= {"x", "y", "z", "psi"}
    for r in ("detection_rate", "isolation_accuracy"):
        ok = faulty[r].notna()
        assert ok.any()
        assert (faulty.loc[ok, f"{r}_lo"] <= faulty.loc[ok, r]).all()
        assert (faulty.loc[ok, r] <= faulty.loc[ok, f"{r}_hi"]).all()

    # the same thresholds as a file: lpvjax simulate --thresholds decides the same flights the same way
    design = api.design(design_dir)
    thr = api.tune(design, far=0.05, n=200, validate_n=0, scenario="paper-faulty")
    thr_file = tmp_path / "thr.json"
    payload = thr.payload | {"thresholds": [float(x) for x in thr.values]}
    thr_file.write_text(json.dumps(payload))
    flights = api.simulate(design, "paper-faulty", n=8, thresholds=thr)
    code, _, err = run_cli(
        [
            "simulate",
            "--design",
            design_dir,
            "--n",
            "8",
            "--thresholds",
            thr_file,
            "--out",
            tmp_path / "run",
            "-q",
        ],
        capsys,
    )
    assert code == 0, err
    cli = pd.read_parquet(tmp_path / "run" / "realizations.parquet")
    assert flights["detected"].any() and (flights["isolated"] == flights["fault_sensor"]).any()
    for c in ("false_alarm", "pre_alarmed", "detected", "isolated"):
        np.testing.assert_array_equal(flights[c].to_numpy(), cli[c].to_numpy(), err_msg=c)
    np.testing.assert_array_equal(flights["detection_delay"].to_numpy(), cli["detection_delay"].to_numpy())


def test_rates_need_decided_flights():
    with pytest.raises(ConfigError, match="rates need decided flights"):
        api.rates(pd.DataFrame({"fault_sensor": [0], "status": ["ok"]}))
