"""``lpvjax sweep [SPEC.toml] --out DIR``: grid of scenarios with a report (resumable)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..choices import Dtype, Engine, FigureFormat, values
from .common import add_quiet, check_output, check_writable, count_int, positive_float, positive_int, say_for

#: The engines (from :mod:`lpvjax.choices`: ``--help`` must not import the evaluation stack).
ENGINES = values(Engine)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "spec",
        nargs="?",
        default=None,
        help="sweep spec, a TOML file (docs/sweeps.md), or - to read it from standard input (default: the "
        "built-in default sweep)",
    )
    p.add_argument(
        "--out", default=None, help="output folder; re-running into it resumes (default: sweep-<spec name>)"
    )
    p.add_argument(
        "--design",
        default=None,
        help="design folder, overrides the spec's [design] and [designs] (default: the spec's, else ./design, else "
        "OUT/design synthesized there once)",
    )
    p.add_argument(
        "--thresholds",
        default=None,
        help="thresholds JSON from 'lpvjax tune', overrides [thresholds] (default: tune as the spec says)",
    )
    p.add_argument(
        "--design-cache",
        default=None,
        metavar="DIR",
        help="cache folder of the designs made from [designs.<name>] configs, one subfolder per config "
        "hash, reused by every sweep that names it (default: [sweep] design_cache, else OUT/designs)",
    )
    p.add_argument(
        "--n",
        type=count_int,
        default=None,
        help="realizations per grid point, overrides [sweep] n (default: the spec's)",
    )
    p.add_argument(
        "--dtype",
        choices=values(Dtype),
        default=None,
        help="precision of the tuning's and the points' simulations, recorded in manifest.json "
        "(default: float32, which changed no decision against float64 on the default and robustness "
        "sweeps, docs/scaling.md; float64 is the reference)",
    )
    g = p.add_argument_group("where the points run (docs/scaling.md)")
    g.add_argument(
        "--engine",
        choices=ENGINES,
        default=Engine.SERIAL,
        help="serial: one point after another in this process; dask: one Dask task per point, on a "
        "local cluster (--workers) or an existing one (--scheduler); needs "
        "pip install 'lpvjax[dask]' (default: %(default)s)",
    )
    g.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        metavar="N",
        help="--engine dask: start a local cluster of this many single-threaded worker processes "
        "(default: the number of CPU cores, unless --scheduler)",
    )
    g.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="--engine dask: use the running Dask scheduler at ADDRESS (tcp://HOST:PORT) instead of a "
        "local cluster (default: none)",
    )
    g.add_argument(
        "--connect-timeout",
        type=positive_float,
        default=10.0,
        metavar="S",
        help="seconds to wait for --scheduler (default: %(default)s)",
    )
    g.add_argument(
        "--compile-cache",
        default=None,
        metavar="DIR",
        help="JAX persistent compilation cache folder, so a process (each Dask worker, a re-run) loads "
        "the compiled simulators instead of compiling them; 'none' turns it off (default: "
        "~/.cache/lpvjax/jax-compile, $LPVJAX_CACHE_DIR/jax-compile if set)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace the report of another spec (or other overrides) in OUT (default: refuse)",
    )
    p.add_argument(
        "--pdf",
        action="store_true",
        help="write every figure as PDF too, beside its PNG (default: PNG only)",
    )
    add_quiet(p)


def _guard_report(out, spec, force: bool) -> None:
    """Refuse (unless ``force``) to replace the report of another spec in ``out`` (its ``manifest.json``), or
    one made with another point layout (an older lpvjax)."""
    import dataclasses
    import json

    from ..errors import ConfigError
    from ..evaluate.sweep.spec import POINT_LAYOUT
    from ..io import MANIFEST

    try:
        old = json.loads((out / MANIFEST).read_text())
    except (OSError, ValueError):
        return
    h = old.get("spec_hash") if isinstance(old, dict) else None
    if h is not None and old.get("layout") != POINT_LAYOUT and not force:
        raise ConfigError(f"--out {out} was made by an older version of lpvjax; re-run with --force")
    if h is not None and h != spec.config_hash() and not force:
        was = old.get("dtype")
        if was in values(Dtype) and was != spec.dtype:
            if dataclasses.replace(spec, dtype=was).config_hash() == h:
                raise ConfigError(
                    f"--out {out} holds this spec's report in {was}; pass --dtype {was} to resume it, "
                    "or give another --out"
                )
        raise ConfigError(
            f"--out {out} holds the report of another spec ({old.get('spec', '?')!r}, or other "
            "--n/--design/--thresholds); give another --out, or pass --force to replace it"
        )


def run(args: argparse.Namespace) -> int:
    from ..evaluate.sweep.engines import CACHE_OFF, default_compile_cache
    from ..evaluate.sweep.spec import default_spec, load_spec

    spec = load_spec(args.spec) if args.spec else default_spec()
    spec = spec.with_overrides(design=args.design, thresholds=args.thresholds, n=args.n, dtype=args.dtype)
    out = check_output(  # locked: a second command into OUT is refused
        f"sweep-{spec.name}" if args.out is None else args.out,
        "dir",
        subdirs=("points", "thresholds", "figures"),
    )
    _guard_report(out, spec, args.force)
    design_cache = None
    if args.design_cache is not None or (spec.named_designs and spec.design_cache):
        design_cache = check_writable(  # shared by sweeps: not locked
            str(args.design_cache or spec.design_cache),  # one of them is set (the condition above)
            "dir",
            option="--design-cache" if args.design_cache else "[sweep] design_cache",
        )
    say = say_for(args)
    cache = args.compile_cache
    _check_compile_cache(cache, args.engine, default_compile_cache, CACHE_OFF)  # before a cluster starts
    return _run_locked(args, spec, out, design_cache, cache, say)


def _run_locked(args: argparse.Namespace, spec, out, design_cache, cache, say) -> int:
    """The sweep, once ``out`` is locked: the engine, the compile cache, the run, the closing line."""
    from ..evaluate.run import run_sweep
    from ..evaluate.sweep.engines import CACHE_OFF, default_compile_cache, enable_compile_cache, make_engine

    engine = make_engine(
        args.engine,
        workers=args.workers,
        scheduler=args.scheduler,
        compile_cache=cache,
        timeout=args.connect_timeout,
    )
    try:
        # this process's own compilations (tuning; the points too with the serial engine) use the cache unless
        # it is turned off; JAX reads the setting at its first compilation
        if cache is not None and cache.lower() not in CACHE_OFF:
            enable_compile_cache(cache)
        elif cache is None:
            enable_compile_cache(default_compile_cache())
        res = run_sweep(
            spec,
            out,
            engine=engine,
            design_cache=design_cache,
            keep_report=not args.force,  # nor a report of designs whose files changed
            figure_formats=[FigureFormat.PDF] if args.pdf else [],
        )
        if engine.name == Engine.DASK:
            say(_compile_line(engine, res.compile_seconds))
    finally:
        engine.close()
    said = "the report's was its first run's; it was kept" if res.report_kept else "as in the report"
    print(
        f"{res.ran} points simulated, {res.skipped} reused; wall time {res.wall_seconds:.0f} s (tuning, simulation, "
        f"aggregation; {said}); report: {out}/report.md"
    )
    return 0


def _check_compile_cache(cache: str | None, engine: str, default, off: tuple[str, ...]) -> None:
    """The compile-cache folder this run would use can be a folder and written (one-line ConfigError naming
    the option or the variables it came from, before any cluster starts or anything compiles)."""
    if cache is not None and cache.lower() in off:
        return
    if cache is not None:
        check_writable(Path(cache).expanduser(), "dir", option="--compile-cache")
    else:
        check_writable(
            default(),
            "dir",
            option="the default compile cache (from $LPVJAX_CACHE_DIR, else "
            "$XDG_CACHE_HOME/lpvjax, else ~/.cache/lpvjax; --compile-cache DIR or 'none' to change it)",
        )


def _compile_line(engine, compile_seconds: dict[str, float]) -> str:
    """``dask: 2 worker processes; compile seconds per process: 6.1, 6.4 ...``: what each worker process spent
    compiling (its warm-up during tuning and its points)."""
    per: dict[int, float] = {}
    for info in engine.warm_info:
        per[info["pid"]] = per.get(info["pid"], 0.0) + float(info["compile_s"])
    for info in engine.task_info:
        per[info["pid"]] = per.get(info["pid"], 0.0) + float(compile_seconds.get(info["key"], 0.0))
    if not engine.task_info:
        return "dask: no point was simulated"
    secs = ", ".join(f"{v:.1f}" for v in per.values())
    procs = f"{len(per)} worker process" + ("es" if len(per) != 1 else "")
    return (
        f"dask: {procs}; compile seconds per process: {secs} (while tuning, then reused; "
        "a few s where the persistent compile cache had the simulator)"
    )
