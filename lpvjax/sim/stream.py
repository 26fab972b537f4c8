"""A simulation written straight into its result folder, chunk by chunk (memory bounded by the chunk size).

:func:`simulate_to` runs the chunks of :mod:`lpvjax.sim.driver` (resumable, as :func:`~lpvjax.sim.driver.simulate`
with ``chunk_dir``) and then appends each chunk's rows and alarm arrays to the files :meth:`SimResult.save`
writes, so ``lpvjax simulate`` can run 10^6 flights in well under a gigabyte.
"""

from __future__ import annotations

import dataclasses
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa  # pandas' Parquet engine (a dependency): its writer appends row groups
import pyarrow.parquet as pq

from ..errors import ConfigError
from ..io import atomic_path, atomic_savez, atomic_write_json
from .cache import CompileCache
from .driver import Run, Tally, assemble, drive, make_plan, run_meta, simulate_traces
from .options import SimOptions
from .prepare import as_design
from .results import ALARM_FILE_KEYS, SimResult
from .scenarios import Scenario

__all__ = ["simulate_to", "FolderSink"]


def simulate_to(
    design,
    scenario: Scenario | str,
    options: SimOptions,
    out: str | Path,
    *,
    thresholds: Any = None,
    onset_noise: Any = None,
    calibration: Any = None,
    cache: CompileCache | None = None,
    fmt: str = "parquet",
    decide: Callable[[SimResult], pd.DataFrame] | None = None,
    extra_meta: dict | None = None,
) -> dict:
    """:func:`simulate` straight into a result folder, chunk by chunk: memory stays bounded by the chunk size.

    Writes what :meth:`SimResult.save` writes (``realizations.<fmt>``, ``alarms.npz``, ``traces.npz`` with
    ``options.traces``, ``run.json`` last), with the same contents and layout (:func:`load_result` reads it
    back), but never holds more than one chunk's results: finished chunks go to ``out/chunks/`` (resumable, as
    :func:`simulate` with ``chunk_dir``), then each chunk is assembled, decided (``decide``, a row-wise function
    of a :class:`SimResult` returning its table, e.g. :func:`lpvjax.evaluate.isolation.decide`) and appended.
    The chunk files are left for the caller to remove.

    Returns
    -------
    dict
        The run's metadata (``run.json``), with ``extra_meta`` merged in.
    """
    if fmt not in ("parquet", "csv"):
        raise ConfigError(f"format must be parquet or csv, got {fmt!r}")
    t_wall = time.perf_counter()
    out = Path(out)
    plan = make_plan(design, scenario, options, thresholds, cache, onset_noise, calibration)
    sink = FolderSink(out, fmt, decide, extra_meta or {})
    return drive(plan, design, sink, chunk_dir=out / "chunks", t_wall=t_wall)


@dataclasses.dataclass
class FolderSink:
    """A run's chunks appended to the files of its result folder, one chunk in memory at a time
    (:func:`simulate_to`)."""

    out: Path
    fmt: str = "parquet"
    decide: Callable[[SimResult], pd.DataFrame] | None = None
    extra_meta: dict = dataclasses.field(default_factory=dict)
    keep: bool = False
    paths: list = dataclasses.field(default_factory=list)

    def add(self, start: int, part: Any) -> None:
        self.paths.append((start, part))

    def _results(self, run: Run):
        """Each chunk assembled (and decided), in order."""
        plan = run.plan
        for start, path in self.paths:
            with np.load(path) as z:
                part = {k: z[k] for k in z.files}
            res = assemble(plan, [part], start)
            res.meta = {
                "tracked": list(plan.info.tracked),
                "sensors": list(plan.info.sensors),
                "incidence": np.asarray(as_design(run.design).incidence).tolist(),
                "eval_start": plan.scenario.eval_start,
                "horizon": plan.scenario.horizon,
            }
            if self.decide is not None:
                res.table = self.decide(res)
            yield res

    def finish(self, run: Run) -> dict:
        out, fmt, plan = self.out, self.fmt, run.plan
        (out / "run.json").unlink(
            missing_ok=True
        )  # the mark of a complete result: removed first, written last
        (out / f"realizations.{'csv' if fmt == 'parquet' else 'parquet'}").unlink(missing_ok=True)
        tally = Tally()
        with atomic_path(out / f"realizations.{fmt}") as tmp:
            writer: Any = None  # csv: True once the header is written; parquet: the ParquetWriter
            for res in self._results(run):
                flat = res.flat_table()
                tally.add(res, plan.scenario)
                if fmt == "csv":
                    flat.to_csv(tmp, mode="a", header=writer is None, index=False)
                    writer = True
                else:
                    table = pa.Table.from_pandas(
                        flat, preserve_index=False, schema=None if writer is None else writer.schema
                    )
                    writer = writer or pq.ParquetWriter(tmp, table.schema)
                    writer.write_table(table)
            if fmt == "parquet" and writer is not None:
                writer.close()
        _write_alarms(out / "alarms.npz", plan, self.paths)
        meta = run_meta(run, plan, run.config_hash, tally)
        if plan.options.traces:
            traces = simulate_traces(plan, min(plan.options.traces, plan.n), on_compile=run.compiling)
            atomic_savez(out / "traces.npz", **traces)
        else:
            (out / "traces.npz").unlink(missing_ok=True)
        meta["streamed"] = True
        meta.update(self.extra_meta)
        meta["wall_s"] = time.perf_counter() - run.t_wall
        atomic_write_json(out / "run.json", meta)
        return meta


def _write_alarms(path: Path, plan, paths) -> None:
    """``alarms.npz`` (the thresholds and the ``(n, p, J)`` alarm arrays), written from the chunk files: one pass
    over the chunks per array, each written into the archive as it is read."""
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
        with zf.open("thresholds.npy", "w", force_zip64=True) as f:
            np.lib.format.write_array(f, np.asarray(plan.thresholds))
        shape = (plan.n, plan.cfg.p, plan.cfg.J)
        for field, key in ALARM_FILE_KEYS.items():
            with zf.open(f"{key}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array_header_2_0(
                    f,
                    {
                        "descr": np.lib.format.dtype_to_descr(np.dtype(float)),
                        "fortran_order": False,
                        "shape": shape,
                    },
                )
                for arr in _alarm_chunks(paths, field):
                    f.write(np.ascontiguousarray(arr, dtype=float).tobytes())


def _alarm_chunks(paths, field: str):
    """The ``(count, p, J)`` alarm array ``field`` of every chunk file, in order (as :func:`assemble` makes it)."""
    for _, path in paths:
        with np.load(path) as z:
            yield np.asarray(z[f"alarms_{field}"], float)
