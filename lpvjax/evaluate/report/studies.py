"""The report sections that compare loops and rules on the same flights: attribution of loop variants,
fault tolerance (the on-line supervisor) and the isolation rules (McNemar)."""

from __future__ import annotations

import pandas as pd

from ...choices import Reconfigure
from ...sim.faults import target_name
from .. import stats
from ..decisions.attribution import attribution_text, variant_summary
from ..decisions.tolerance import reconfiguring, tolerance_summary, tolerance_table
from .common import md_table
from .plots import cell_magnitude

__all__ = ["attribution_section", "tolerance_section", "rules_section"]


def attribution_section(run, sensors, spec) -> list[str]:
    """Loop variants against the reference variant (sweeps/attribution.toml)."""
    # variants that only add the on-line supervisor change no decision (up to the first alarm the flights are
    # the same): they are compared in the fault-tolerance section, not here
    loop = [
        v
        for v in pd.unique(run.decided["variant"])
        if set(spec.variants.get(v, {})) - {"reconfigure", "description"} or v == "default"
    ]
    if len(loop) < 2:
        return []
    summ = variant_summary(run.decided[run.decided["variant"].isin(loop)], sensors, spec.level)
    desc = {k: v.get("description", "") for k, v in spec.variants.items()}
    thr = (
        "every variant uses the thresholds tuned on the loop of variant "
        f"`{spec.tune_variant}` ([thresholds] tune_variant: a variant's false-alarm rate shows what its mismatch "
        "does to them)"
        if getattr(spec, "tune_variant", None)
        else "its own thresholds, tuned to the same false-alarm target"
    )
    L = [
        "## Attribution of loop variants\n",
        f"Each variant flies the same faults and seeds with one mechanism of the loop changed ({thr}). `floor_<s>`: median fault-free persistent peak of the residual "
        "without sensor s (sensor units); `isolation`: correctly isolated / evaluable faulty flights over every "
        "faulty cell of the variant (primary rule; a miss counts against it), then per |magnitude|.\n",
        md_table(summ) + "\n",
        attribution_text(summ, desc) + "\n",
    ]
    L += [f"- `{k}`: {v}" for k, v in desc.items() if v]
    return L + [""]


def tolerance_section(run, sensors, spec) -> list[str]:
    """Variants with and without the on-line supervisor (sweeps/reconfiguration.toml): tracking, tilt, divergence."""
    names = list(pd.unique(run.decided["variant"]))
    modes = reconfiguring(spec.variants, names)
    if len(names) < 2 or all(m == Reconfigure.OFF for m in modes.values()):
        return []
    tracked = list(next(iter(run.designs.values())).tracked) if run.designs else list(sensors)
    t = tolerance_table(run.decided, sensors, tracked, spec.level, spec.seed)
    if t.empty:
        return []
    return [
        "## Fault tolerance: the on-line supervisor\n",
        "The same faulty flights with and without the on-line supervisor (lpvjax.sim.blocks.supervisor; "
        'docs/attribution.md, "Reconfiguration"): at the first alarm the controller holds the model '
        "prediction, the directional rule isolates on-line after the early window, then `bank` switches the "
        "feedback to the bank member without the isolated sensor and `accommodate` estimates that sensor's "
        "bias, subtracts it and restarts the observers. `rmse`: mean post-onset RMS tracking error of the "
        "faulty sensor's channel (m or rad, valid flights); `tilt`: mean largest tilt after onset (rad); "
        "`diverged`: share of the cell's flights; `online_correct`: share of valid flights the supervisor "
        f"isolated correctly; `d_rmse` [`d_lo`, `d_hi`], `p`: median paired change of `rmse` against "
        f"`{names[0]}` on the same realizations, bootstrap interval and sign-flip p-value.\n",
        tolerance_summary(t, modes) + "\n",
        md_table(t) + "\n",
    ]


def rules_section(run, sensors, spec) -> list[str]:
    """The isolation rules of the sweep compared pairwise on the same flights (McNemar on correct isolation)."""
    if len(spec.rules) < 2:
        return []
    d = run.decided
    f = d[(d["fault_sensor"] >= 0) & (d["status"] == "ok")]
    if (
        "pre_alarmed" in f.columns
    ):  # evaluable: valid and not pre-alarmed (the denominator of the isolation rates)
        f = f[~f["pre_alarmed"].fillna(False).astype(bool)]
    if f.empty:
        return []
    primary = spec.rules[0]
    ok_p = (f["detected"] & (f["isolated"] == f["fault_sensor"])).to_numpy(bool)
    rows = []
    for rule in spec.rules[1:]:
        ok_r = (f["detected"] & (f[f"isolated_{rule}"] == f["fault_sensor"])).to_numpy(bool)
        # per fault type: a bias of 0.05 m and a drift of 0.05 m/s are different cells
        for key, idx in f.groupby(["variant", "fault_type", "fault_sensor", "magnitude"]).indices.items():
            mc = stats.mcnemar(ok_p[idx], ok_r[idx])
            sensor = target_name(int(key[2]), sensors)
            rows.append(
                {
                    "variant": key[0],
                    "fault": key[1],
                    "sensor": sensor,
                    "magnitude": cell_magnitude(key[1], key[3], sensor),
                    f"{primary} correct / evaluable": ok_p[idx].mean(),
                    "other rule": rule,
                    "other correct / evaluable": ok_r[idx].mean(),
                    f"only {primary}": mc.b,
                    "only other": mc.c,
                    "McNemar p": mc.pvalue,
                    "n": len(idx),
                }
            )
    t = pd.DataFrame(rows)
    if t["variant"].nunique() == 1:
        t = t.drop(columns="variant")
    overall = {
        r: float((f["detected"] & (f[f"isolated_{r}"] == f["fault_sensor"])).mean()) for r in spec.rules[1:]
    }
    L = [
        "## Isolation rules compared (same flights)\n",
        f"Primary rule `{primary}` (its decisions are the `isolated` column and every isolation number above) "
        f"against {', '.join(f'`{r}`' for r in spec.rules[1:])}: share of evaluable faulty flights (valid, "
        "not pre-alarmed; `n`) correctly isolated, flights only one rule got right, and the exact McNemar p-value on those discordant pairs "
        f"(docs/attribution.md). Over every faulty cell: `{primary}` {100 * ok_p.mean():.1f} %, "
        + ", ".join(f"`{r}` {100 * v:.1f} %" for r, v in overall.items())
        + ".\n",
        md_table(t) + "\n",
    ]
    return L
