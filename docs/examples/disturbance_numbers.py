"""The numbers of docs/disturbances.md: MIL-F-8785C presets at 10 m and the rotor-drag accelerations they give.

Run: ``python docs/examples/disturbance_numbers.py`` (a few seconds).  A hovering vehicle (ground velocity 0,
level) in the wind of :mod:`lpvjax.sim.blocks.wind`, drag of :mod:`lpvjax.sim.blocks.plant`, 2000 flights of 60 s at
dt = 0.05 s with a stationary start, direction uniform in [0, 360) deg.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from lpvjax.runtime import configure

configure(x64=True)

from lpvjax.sim.blocks import wind as dryden  # noqa: E402  (the Dryden model lives in the wind block)
from lpvjax.sim.blocks.plant import drag_acceleration  # noqa: E402
from lpvjax.sim.blocks.wind import parse_wind, wind_params  # noqa: E402

N, T, DT = 2000, 60.0, 0.05
#: Bluff body of a 0.7 kg quadrotor: C_d A = 0.015 m^2, rho = 1.225 kg/m^3: k_q = rho C_d A / (2 m).
K_Q = 1.225 * 0.015 / (2 * 0.7)


def presets() -> None:
    print("| preset | W20 (kt) | sigma_u = sigma_v (m/s) | sigma_w (m/s) | L_u = L_v (m) | L_w (m) |")
    print("|---|---|---|---|---|---|")
    for name, w20 in dryden.PRESETS.items():
        s, L = dryden.low_altitude(w20, 10.0)
        print(f"| {name} | {w20:.0f} | {s[0]:.3f} | {s[2]:.3f} | {L[0]:.1f} | {L[2]:.1f} |")


def _one(p, cf, nk):
    """Drag acceleration ``(K, 3)`` of one hovering, level flight, in the wind axes (along, cross, vertical)."""
    w = dryden.turbulence_sequence(p, nk)
    a = jax.vmap(lambda wk: drag_acceleration(jnp.zeros(3), wk, jnp.zeros(3), cf))(w)
    c, s = p.heading[0], p.heading[1]
    return jnp.stack([c * a[:, 0] + s * a[:, 1], -s * a[:, 0] + c * a[:, 1], a[:, 2]], axis=-1)


_flights = jax.jit(jax.vmap(_one))


def drag_stats(preset: str, mean_speed: float, c: float, k_q: float) -> dict[str, float]:
    """Drag statistics (m/s^2) of a hovering, level vehicle: the steady part (the mean wind's drag), the
    ensemble std of the turbulent part along / cross / vertical, and the along-wind std within a flight."""
    spec = parse_wind(
        {
            "preset": preset,
            "altitude": 10.0,
            "mean_speed": mean_speed,
            "direction": {"uniform": [0.0, 360.0]},
            "drag_xy": c,
            "drag_z": c,
            "drag_quad": k_q,
        }
    )
    prm, coef = wind_params(spec, seed=0, start=0, n=N, dt=DT)
    K = int(T / DT)
    normals = jax.random.normal(jax.random.PRNGKey(1), (N, K, dryden.N_STATES), dtype=jnp.float64)
    a = np.asarray(_flights(prm, coef, normals))  # (N, K, 3) wind axes
    steady = c * mean_speed + k_q * mean_speed**2  # drag of the mean wind alone
    turb = a - np.array([-steady, 0.0, 0.0])
    return {
        "steady": steady,
        "along": float(turb[..., 0].std()),
        "cross": float(turb[..., 1].std()),
        "vertical": float(turb[..., 2].std()),
        "within": float(np.sqrt(a[..., 0].var(axis=1).mean())),
    }


def drag_table() -> None:
    print(
        "\n| preset | U (m/s) | c_xy = c_z (1/s) | k_q (1/m) | steady | std along | std cross | std vertical "
        "| std along, within 60 s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for preset in ("light", "moderate"):
        for U in (0.0, 5.0):
            for c, kq in ((0.15, 0.0), (0.3, 0.0), (0.3, K_Q)):
                d = drag_stats(preset, U, c, kq)
                print(
                    f"| {preset} | {U:.0f} | {c:.2f} | {kq:.4f} | {d['steady']:.3f} | {d['along']:.3f} "
                    f"| {d['cross']:.3f} | {d['vertical']:.3f} | {d['within']:.3f} |"
                )


if __name__ == "__main__":
    presets()
    drag_table()
