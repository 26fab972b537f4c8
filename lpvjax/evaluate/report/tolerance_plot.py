"""The fault-tolerance figure: per faulty sensor the post-onset RMS error and the largest tilt against the fault
magnitude, one line per loop variant (the report's section "Fault tolerance")."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ...choices import FaultType  # noqa: E402
from ...sim.faults import IMU_TARGETS, fault_targets  # noqa: E402
from .plots import log_scale, magnitude_unit, sensor_unit  # noqa: E402

__all__ = ["plot_tolerance"]


def plot_tolerance(table: pd.DataFrame, sensors: Sequence[str], fault_type: str = FaultType.BIAS):
    """Fault tolerance per faulty sensor (columns): the faulty channel's post-onset RMS error (top, log scale)
    and the largest tilt after onset (bottom) vs |magnitude|, one line per loop variant, from
    :func:`lpvjax.evaluate.decisions.tolerance.tolerance_table`; a cell whose flights all diverged has no point and is
    marked with an x on the axis.  Returns the figure."""
    cols = [s for s in fault_targets(sensors, reads_imu=True) if s in set(table["sensor"])]
    fig, axs = plt.subplots(2, len(cols), figsize=(3.9 * len(cols), 6.2), squeeze=False, sharex="col")
    for j, s in enumerate(cols):
        g = table[table["sensor"] == s]
        unit = magnitude_unit(s, fault_type)
        for v, gv in g.groupby("variant", sort=False):
            gv = gv.sort_values("magnitude")
            m = gv["magnitude"].abs().to_numpy(float)
            for row, key in ((0, "rmse"), (1, "tilt")):
                y = gv[key].to_numpy(float)
                (line,) = axs[row, j].plot(m[np.isfinite(y)], y[np.isfinite(y)], "o-", label=str(v))
                lost = ~np.isfinite(y) & (gv["diverged"].to_numpy(float) >= 1.0)
                if lost.any():  # every flight diverged: nothing to average; an x on the axis
                    axs[row, j].plot(
                        m[lost],
                        np.zeros(lost.sum()),
                        "x",
                        ms=9,
                        mew=2,
                        color=line.get_color(),
                        clip_on=False,
                        transform=axs[row, j].get_xaxis_transform(),
                    )
        log_scale(axs[0, j], "y")
        axs[0, j].set_title(f"{fault_type} on {s}")
        what = "the position" if s in IMU_TARGETS else s  # an IMU fault: the tracked x, y, z together
        unit_err = "m" if s in IMU_TARGETS else sensor_unit(s) or "-"
        axs[0, j].set_ylabel(f"RMS error of {what} after onset ({unit_err})")
        axs[1, j].set_ylabel("largest tilt after onset (rad)")
        axs[1, j].set_xlabel(f"|fault magnitude| ({unit})")
        for ax in axs[:, j]:
            ax.grid(True, alpha=0.3)
    axs[0, 0].legend(fontsize=8, title="variant", title_fontsize=8)
    fig.tight_layout()
    return fig
