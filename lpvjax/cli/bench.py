"""``lpvjax bench``: JAX batch vs vectorized NumPy on the fault-free closed loop (JSON lines on stdout)."""

from __future__ import annotations

import argparse

from ..errors import ConfigError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--design", default=None, help="design folder (default: synthesize the default design)")
    p.add_argument("--n", type=int, default=2048, help="JAX realizations (default 2048)")
    p.add_argument("--horizon", type=float, default=60.0, help="horizon in s (default 60)")
    p.add_argument("--chunk", type=int, default=None, help="realizations per compiled call (default n)")
    p.add_argument("--numpy-n", type=int, default=256, help="NumPy realizations (default 256)")
    p.add_argument("--dtype", choices=("float64", "float32"), default="float64")
    p.add_argument("--layout", choices=("fused", "blocks"), default="fused")
    p.add_argument("--devices", type=int, default=1,
                   help="split chunks over this many host devices with pmap (sets XLA_FLAGS before JAX starts)")
    p.add_argument("--repeat", type=int, default=2)


def run(args: argparse.Namespace) -> int:

    if args.n < 1 or args.numpy_n < 1 or args.devices < 1 or args.repeat < 1:
        raise ConfigError("--n, --numpy-n, --devices and --repeat must be >= 1")
    from ..sim.bench import run_bench

    if args.design:
        from ..design.file import load_design

        design = load_design(args.design)
    else:
        from ..design import DesignConfig, synthesize

        design = synthesize(DesignConfig())
    run_bench(design, n=args.n, horizon=args.horizon, numpy_n=args.numpy_n, chunk=args.chunk, dtype=args.dtype,
              layout=args.layout, devices=args.devices, repeat=args.repeat)
    return 0
