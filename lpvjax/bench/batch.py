"""Speed benchmark: the JAX batch against a NumPy implementation vectorized over realizations.

The NumPy batch (:func:`numpy_batch`) runs the same closed loop as
:func:`lpvjax.sim.step.step` (nonlinear plant with RK4, fused observer
products, controller, residuals, persistent alarms on the threshold grid,
tracking statistics) with realizations on the leading axis of every array and
BLAS products; its disturbance comes from NumPy's generator (timings only).
"""

from __future__ import annotations

import dataclasses
import json
import math
import resource
import time
from collections.abc import Callable
from typing import Any

import jax
import numpy as np
from numpy.typing import DTypeLike

from ..choices import (
    DisturbanceOn,
    Dtype,
    EstimateInit,
    InputRotation,
    IntegratorInit,
    Layout,
    StateFeedback,
    values,
)
from ..design.lpv import to_design_state
from ..sim.driver import make_plan, run_chunk
from ..sim.options import SimOptions
from ..sim.prepare import DesignInfo
from ..sim.scenarios import load_scenario
from .floor import time_floor


def peak_rss_mib() -> float:
    """Peak resident memory of this process (MiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def matmul_gflops(n: int = 1024, dtype: DTypeLike = np.float64, repeat: int = 5) -> float:
    """Dense matrix-multiply rate of this machine (NumPy/BLAS), GFLOP/s."""
    a = np.random.default_rng(0).standard_normal((n, n)).astype(dtype)
    np.matmul(a, a)  # warm-up
    t0 = time.perf_counter()
    for _ in range(repeat):
        np.matmul(a, a)
    return 2.0 * n**3 * repeat / (time.perf_counter() - t0) / 1e9


def useful_flops_per_step(info: DesignInfo) -> float:
    """Floating-point operations of one realization-step that the equations need (not the padded products).

    Observers: per vertex ``N z + G mu + L y`` for the main observer and every bank member, blended;
    controller ``K_j [x; eps]`` per vertex; residuals; RK4 (4 evaluations of Eq. 3, ~60 flops each, trig
    counted as 1).
    """
    h, n, m, p, t, dims = info.h, info.n, info.m, info.p, info.t, info.bank_dims
    obs = h * (2 * n * (n + m + p)) + sum(h * 2 * d * (d + m + p - 1) for d in dims)
    ctrl = h * 2 * m * (n + t)
    res = sum(2 * (p - 1) * (d + p - 1) for d in dims)
    plant = 4 * 60 + 40
    return float(obs + ctrl + res + plant + 3 * h * (n + sum(dims)))


def _np_dyn(x: np.ndarray, u: np.ndarray, prm, extra: np.ndarray) -> np.ndarray:
    m, g, Ix, Iy, Iz, d = prm.mass, prm.g, prm.Ix, prm.Iy, prm.Iz, prm.arm
    psi, th, ph = x[:, 3], x[:, 4], x[:, 5]
    p, q, r = x[:, 9], x[:, 10], x[:, 11]
    sps, cps, sth, cth, sph, cph = np.sin(psi), np.cos(psi), np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
    u1 = u[:, 0]
    out = np.empty_like(x)
    out[:, 0:3] = x[:, 6:9]
    a = q * sph + r * cph
    out[:, 3] = a / cth
    out[:, 4] = q * cph - r * sph
    out[:, 5] = p + a * sth / cth
    out[:, 6] = -(cph * cps * sth + sph * sps) * u1 / m
    out[:, 7] = -(cph * sth * sps - cps * sph) * u1 / m
    out[:, 8] = g - cth * cph * u1 / m
    out[:, 9] = (Iy - Iz) / Ix * q * r + d / Ix * u[:, 1]
    out[:, 10] = (Iz - Ix) / Iy * p * r + d / Iy * u[:, 2]
    out[:, 11] = (Ix - Iy) / Iz * p * q + u[:, 3] / Iz
    out += extra
    return out


def numpy_batch(plan, n: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Run ``n`` fault-free realizations of ``plan`` (fused layout, estimated feedback) vectorized in NumPy."""
    cfg, D = plan.cfg, plan.D
    if (
        cfg.layout != Layout.FUSED
        or cfg.state_feedback != StateFeedback.ESTIMATED
        or cfg.n_faults
        or cfg.saturation is not None
        or plan.scenario.disturbance_on != DisturbanceOn.BOTH
    ):
        raise ValueError(
            "numpy_batch supports the default configuration (fused, estimated, no faults/saturation)"
        )
    dt, prm, h, m, p, t = cfg.dt, cfg.params, cfg.h, cfg.m, cfg.p, cfg.t
    M1, M2, Mt = (np.asarray(a, float) for a in (D.M1, D.M2, D.Mt))
    verts, Dd, u_eq = (np.asarray(a, float) for a in (D.psi_vertices, D.Dd, D.u_eq))
    sidx, tidx = list(cfg.sensor_idx), list(cfg.tracked_idx)
    rphys = np.asarray(cfg.r_phys)
    thr = plan.thresholds
    J = thr.shape[1]
    P = cfg.persistence
    rng = np.random.default_rng(seed)
    x = np.tile(np.asarray(plan.scenario.x0, float), (n, 1))
    d0 = plan.scenario.amplitude * (2 * rng.random(n) - 1)
    y0 = x[:, sidx] + d0[:, None] * Dd
    if cfg.estimate_init == EstimateInit.MEASURED:  # measured components of x_hat(0) from y(0)
        xh0 = np.tile(np.asarray(plan.init.xhat0, float), (n, 1))
        xh0[:, sidx] = y0
        xi0 = np.stack([np.asarray(to_design_state(v, cfg.coordinates)) for v in xh0])
        s = xi0 @ np.asarray(plan.D.Smap, float).T - y0 @ plan.D.Sy.T
    else:
        s = plan.init.s_const[None, :] - y0 @ plan.D.Sy.T
    yaw = np.stack([y0[:, cfg.psi_sensor], np.zeros(n)], axis=1)
    yA, yB, yL = (np.asarray(a, float) for a in (D.yaw_A, D.yaw_B, D.yaw_L))
    eps = np.zeros((n, t))
    T2psi = np.asarray(D.T2psi, float)
    if cfg.integrator_init == IntegratorInit.BUMPLESS:
        Kc = np.asarray(D.K, float)
        a0 = -0.5 * ((y0[:, cfg.psi_sensor][:, None] - verts[None, :]) / cfg.sigma) ** 2
        r0 = np.exp(a0 - a0.max(axis=1, keepdims=True))
        r0 /= r0.sum(axis=1, keepdims=True)
        if h == 1:
            r0 = np.ones((n, 1))
        Kb = np.einsum("nh,hmk->nmk", r0, Kc)
        xfb = s[:, : cfg.n] + y0 @ plan.init.T2.T
        eps = -np.linalg.solve(Kb[:, :, cfg.n :], np.einsum("nmk,nk->nm", Kb[:, :, : cfg.n], xfb)[..., None])[
            ..., 0
        ]
    rbuf = np.zeros((P, n, p))
    pk = np.full((4, n, p), -np.inf)
    first_pre = np.full((n, p, J), np.inf)
    tpre = np.zeros((n, p, J))
    sse = np.zeros((2, n, t))
    ibar = 0.5 * (prm.Ix + prm.Iy)
    k_start = plan.k_start
    d = np.zeros(n)
    for k in range(cfg.n_steps):
        tk = k * dt
        d = plan.scenario.amplitude * (2 * rng.random(n) - 1) if k % cfg.hold == 0 else d
        y = x[:, sidx] + d[:, None] * Dd
        psi_m = y[:, cfg.psi_sensor]
        use_yaw = cfg.input_rotation == InputRotation.YAW_OBSERVER
        if h == 1:  # collapsed vertices (prepare_design): no blend, as in the JAX step
            rho = np.ones((n, 1))
        else:
            a = -0.5 * (((yaw[:, 0] if use_yaw else psi_m)[:, None] - verts[None, :]) / cfg.sigma) ** 2
            w_ = np.exp(a - a.max(axis=1, keepdims=True))
            rho = w_ / w_.sum(axis=1, keepdims=True)
        o1 = np.concatenate([s, eps, y], axis=1) @ M1
        mu = np.einsum("nh,nhm->nm", rho, o1[:, : h * m].reshape(n, h, m))
        rv = o1[:, h * m :].reshape(n, p, p - 1)
        r = np.sqrt((rv * rv).sum(axis=2))
        # to_physical_input (heading coordinates)
        psi_u = {
            InputRotation.ESTIMATED: s[:, 3] + y @ T2psi,
            InputRotation.YAW_OBSERVER: yaw[:, 0],
            InputRotation.TRUE: x[:, 3],
        }.get(cfg.input_rotation, psi_m)
        c, sn = np.cos(psi_u), np.sin(psi_u)
        v1, v2 = mu[:, 1], mu[:, 2]
        w0 = -(c * v1 + sn * v2) * (prm.arm / ibar)
        w1 = -(sn * v1 - c * v2) * (prm.arm / ibar)
        u = np.stack([u_eq[0] + mu[:, 0], w1 * prm.Ix / prm.arm, w0 * prm.Iy / prm.arm, mu[:, 3]], axis=1)
        o2 = (np.concatenate([s, mu, y], axis=1) @ M2).reshape(n, h, -1)
        sdot = np.einsum("nh,nhk->nk", rho, o2)
        y_t = np.concatenate([s, y], axis=1) @ Mt
        extra = d[:, None] * rphys[None, :]
        k1 = _np_dyn(x, u, prm, extra)
        k2 = _np_dyn(x + 0.5 * dt * k1, u, prm, extra)
        k3 = _np_dyn(x + 0.5 * dt * k2, u, prm, extra)
        k4 = _np_dyn(x + dt * k3, u, prm, extra)
        e = x[:, tidx] - plan.ws[k]
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        s = s + dt * sdot
        eps = eps + dt * (plan.ws[k] - y_t)
        if use_yaw:
            yaw = yaw + dt * (yaw @ yA.T + u[:, 3:4] * yB[None] + (psi_m - yaw[:, 0])[:, None] * yL[None])
        rbuf[k % P] = r
        pr = rbuf.min(axis=0)
        if k >= k_start:
            np.maximum(pk[0], r, out=pk[0])
            np.maximum(pk[2], pr, out=pk[2])
            al = pr[:, :, None] > thr[None]
            first_pre = np.where(al & np.isinf(first_pre), tk, first_pre)
            tpre += al * dt
            sse[0] += e * e
    return {"x": x, "pk": pk, "first_alarm_pre": first_pre, "alarm_time_pre": tpre, "sse": sse}


def _line(obj: dict[str, Any]) -> None:
    print(json.dumps(obj), flush=True)


_GEMM_CODE = (
    "import sys; sys.path[:0] = [{path!r}]; import numpy as np; from lpvjax.bench.batch import matmul_gflops; "
    "print(matmul_gflops(dtype=np.{dtype}))"
)


def gemm_per_core_gflops(dtype: str = Dtype.FLOAT64) -> float:
    """Single-threaded dense matrix-multiply rate (NumPy/BLAS limited to one thread), GFLOP/s.

    BLAS reads its thread count when it loads, so the rate is measured in a fresh interpreter.
    """
    import os
    import subprocess
    import sys
    from pathlib import Path

    one = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")}
    root = str(Path(__file__).resolve().parents[2])
    r = subprocess.run(
        [sys.executable, "-c", _GEMM_CODE.format(path=root, dtype=dtype)],
        capture_output=True,
        text=True,
        timeout=300,
        env=os.environ | one,
        check=True,
    )
    return float(r.stdout.strip().splitlines()[-1])


def max_rel_deviation(a: dict[str, np.ndarray], b: dict[str, np.ndarray], dt: float) -> dict[str, float]:
    """Largest relative difference of the statistics of two chunk outputs of the same realizations.

    Residual peaks (``peak``: ``peaks_peak_pre``, ``ppeak``: persistent peaks) and tracking ISE (``ise``,
    ``dt * sse_pre``), over entries finite in both.
    """
    res = {}
    for name, key, scale in (
        ("peak", "peaks_peak_pre", 1.0),
        ("ppeak", "peaks_ppeak_pre", 1.0),
        ("ise", "tracking_sse_pre", dt),
    ):
        x, y = (np.asarray(v[key], float) * scale for v in (a, b))
        ok = np.isfinite(x) & np.isfinite(y) & (x != 0)
        res[name] = float(np.max(np.abs(x[ok] - y[ok]) / np.abs(x[ok]))) if ok.any() else float("nan")
    return res


def _time_jax(
    design,
    sc,
    n: int,
    chunk: int,
    dtype: str,
    layout: str,
    devices: int | None,
    repeat: int,
    collapse: bool,
    out: Callable[[dict], None],
) -> tuple[Any, dict[str, np.ndarray], float, float, float]:
    """Compile and time the JAX batch in one precision: ``(plan, first chunk's output, best rate, compile s, best
    rate per CPU second of this process)``."""
    plan = make_plan(
        design,
        sc,
        SimOptions(n=n, seed=0, chunk=chunk, dtype=dtype, layout=layout, devices=devices, collapse=collapse),
    )
    t0 = time.perf_counter()
    part = run_chunk(plan, 0, plan.chunk)
    first = time.perf_counter() - t0
    compile_s = float(part["compile_s"])
    ok = bool(np.all(part["status"] == 0)) and bool(np.all(np.isfinite(part["peaks_peak_pre"])))
    out(
        {
            "stage": "jax_compile",
            "dtype": dtype,
            "compile_s": compile_s,
            "first_call_s": first,
            "chunk": plan.chunk,
            "padded": plan.padded,
            "devices": plan.devices,
            "vertices": plan.cfg.h,
            "all_ok_finite": ok,
        }
    )
    best = cpu_best = math.inf
    for i in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        done = 0
        while done < n:
            cnt = min(plan.chunk, n - done)
            run_chunk(plan, done, cnt)
            done += cnt
        dt_, cpu = time.perf_counter() - t0, time.process_time() - c0
        best, cpu_best = min(best, dt_), min(cpu_best, cpu)
        out(
            {
                "stage": "jax_run",
                "dtype": dtype,
                "repeat": i,
                "n": n,
                "seconds": dt_,
                "cpu_seconds": cpu,
                "realizations_per_s": n / dt_,
            }
        )
    return plan, part, n / best, compile_s, n / cpu_best


def _floor(plan, n: int, repeat: int, out: Callable[[dict], None]) -> dict[str, Any]:
    """Time the floor of ``plan`` (:func:`lpvjax.bench.floor.time_floor`) and emit its line."""
    ft = time_floor(plan, n, repeat, out)
    res = {
        "floor_realizations_per_s": ft.rate,
        "floor_cpu_realizations_per_s": ft.cpu_rate,
        "floor_compile_s": ft.compile_s,
        "floor_finite": ft.finite,
    }
    out({"stage": "floor", "dtype": plan.cfg.dtype, **res})
    return res


def run_bench(
    design,
    n: int = 2048,
    horizon: float = 60.0,
    numpy_n: int = 256,
    chunk: int | None = None,
    dtypes: tuple[str, ...] = values(Dtype),
    layout: str = Layout.FUSED,
    devices: int | None = None,
    repeat: int = 2,
    out: Callable[[dict], None] = _line,
    eval_start: float | None = None,
    collapse: bool = True,
    say: Callable[[str], None] | None = None,
    floor: bool = True,
) -> dict[str, Any]:
    """Time the JAX batch (each of ``dtypes``) and the NumPy batch on the fault-free scenario; emit JSON lines.

    The NumPy batch is timed on ``numpy_n`` realizations and a shorter horizon (its cost is linear in both)
    and scaled to realizations per second at ``horizon``.  ``eval_start`` (s) overrides the scenario's 10 s,
    so that flights of 10 s or less can be timed.  With float64 and float32 both timed, the summary gives the
    largest relative deviation of their statistics on the same realizations (``float32_max_rel_dev``).  The
    GEMM fraction compares the distinct work (flops of :func:`useful_flops_per_step` after the vertex
    collapse) done per device with a single-threaded BLAS matrix multiply (:func:`gemm_per_core_gflops`).
    ``say`` gets a human-readable summary (the JSON lines go to ``out``).  With ``floor`` each dtype's step is
    followed, in the same process, by the bare plant-plus-products loop of the same design, realizations, devices
    and horizon (:mod:`lpvjax.bench.floor`, fused layout only); the summary's dtype entry gets ``floor_realizations_per_s``,
    ``floor_cpu_realizations_per_s``, ``floor_compile_s``, ``floor_finite``, ``step_over_floor`` (step rate / floor
    rate) and ``cpu_step_over_floor`` (the same per CPU second of this process, less noisy on a shared machine;
    the step's own is ``cpu_realizations_per_s``).

    Returns
    -------
    dict
        The summary (the last JSON line); ``jax_realizations_per_s`` is the first dtype's rate.
    """
    sc = load_scenario("fault-free").replace(horizon=horizon, eval_start=eval_start)
    chunk = chunk or n
    runs, floors = {}, {}
    for dt_ in dtypes:  # each dtype's floor right after its step, in this process (compare the two)
        runs[dt_] = _time_jax(design, sc, n, chunk, dt_, layout, devices, repeat, collapse, out)
        if floor and layout == Layout.FUSED:
            floors[dt_] = _floor(runs[dt_][0], n, repeat, out)
    plan = runs[dtypes[0]][0]
    # NumPy: shorter horizon, scaled
    np_h = min(horizon, 6.0)
    np_plan = make_plan(
        design,
        sc.replace(horizon=np_h, eval_start=min(sc.eval_start, np_h / 2)),
        SimOptions(n=numpy_n, seed=0, chunk=numpy_n, collapse=collapse),
    )
    t0 = time.perf_counter()
    numpy_batch(np_plan, numpy_n)
    np_s = time.perf_counter() - t0
    np_rate = numpy_n / (np_s * horizon / np_h)
    out(
        {
            "stage": "numpy_run",
            "n": numpy_n,
            "horizon": np_h,
            "seconds": np_s,
            "realizations_per_s_at_horizon": np_rate,
        }
    )
    info = plan.info
    distinct = useful_flops_per_step(info)
    polytopic = useful_flops_per_step(dataclasses.replace(info, h=info.collapse["h_design"]))
    steps = plan.cfg.n_steps
    ndev = plan.devices
    jax_rate = runs[dtypes[0]][2]
    summary: dict[str, Any] = {
        "n": n,
        "horizon": horizon,
        "n_steps": steps,
        "dtype": dtypes[0],
        "dtypes": list(dtypes),
        "layout": layout,
        "devices": ndev,
        "chunk": plan.chunk,
        "jax_realizations_per_s": jax_rate,
        "numpy_realizations_per_s": np_rate,
        "ratio": jax_rate / np_rate,
        "compile_s": runs[dtypes[0]][3],
        "peak_rss_mib": peak_rss_mib(),
        "vertices": plan.cfg.h,
        "vertex_collapse": info.collapse,
        "distinct_flops_per_step": distinct,
        "polytopic_flops_per_step": polytopic,
        "useful_flops_per_step": distinct,
        "useful_gflops": jax_rate * steps * distinct / 1e9,
        "matmul_gflops": matmul_gflops(dtype=np.float32 if dtypes[0] == Dtype.FLOAT32 else np.float64),
        "jax": jax.__version__,
        "backend": jax.default_backend(),
        "local_devices": jax.local_device_count(),
    }
    for dt_, (_, _, rate, comp, cpu_rate) in runs.items():
        gemm = gemm_per_core_gflops(dt_)
        per_dev = rate * steps * distinct / ndev / 1e9
        summary[dt_] = {
            "realizations_per_s": rate,
            "per_device_realizations_per_s": rate / ndev,
            "compile_s": comp,
            "gemm_per_core_gflops": gemm,
            "distinct_gflops_per_device": per_dev,
            "gemm_fraction": per_dev / gemm,
        }
        summary[dt_]["cpu_realizations_per_s"] = cpu_rate
        if dt_ in floors:
            f = floors[dt_]
            summary[dt_].update(
                f
                | {
                    "step_over_floor": rate / f["floor_realizations_per_s"],
                    "cpu_step_over_floor": cpu_rate / f["floor_cpu_realizations_per_s"],
                }
            )
    if Dtype.FLOAT64 in runs and Dtype.FLOAT32 in runs:
        summary["float32_max_rel_dev"] = max_rel_deviation(
            runs[Dtype.FLOAT64][1], runs[Dtype.FLOAT32][1], plan.cfg.dt
        )
    out(summary)
    if say is not None:
        say(
            f"backend {summary['backend']}, {ndev} device(s), {plan.cfg.h} vertex (of "
            f"{info.collapse['h_design']}) blended, {distinct:.0f} distinct flops per realization-step "
            f"({polytopic:.0f} polytopic)"
        )
        for dt_ in runs:
            r = summary[dt_]
            say(
                f"{dt_}: {r['realizations_per_s']:.1f} realizations/s ({r['per_device_realizations_per_s']:.1f} per "
                f"device), GEMM {r['gemm_per_core_gflops']:.1f} GFLOP/s per core, distinct work "
                f"{r['distinct_gflops_per_device']:.2f} GFLOP/s per device = {100 * r['gemm_fraction']:.1f} % of it"
            )
            if "step_over_floor" in r:
                say(
                    f"{dt_}: step {r['realizations_per_s']:.1f} realizations/s, floor (bare plant-plus-products "
                    f"loop) {r['floor_realizations_per_s']:.1f}/s, step/floor {r['step_over_floor']:.3f}; per CPU "
                    f"second {r['cpu_realizations_per_s']:.1f} and {r['floor_cpu_realizations_per_s']:.1f}/s, "
                    f"step/floor {r['cpu_step_over_floor']:.3f}"
                )
        if "float32_max_rel_dev" in summary:
            dv = summary["float32_max_rel_dev"]
            say(
                f"float32 vs float64, same realizations: max relative deviation peaks {dv['peak']:.1e}, persistent "
                f"peaks {dv['ppeak']:.1e}, tracking ISE {dv['ise']:.1e}"
            )
        say(f"NumPy batch {np_rate:.1f} realizations/s; JAX/NumPy {jax_rate / np_rate:.2f}")
    return summary
