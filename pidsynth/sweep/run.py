"""Running a sweep: serially, on a local process pool or on a Dask cluster; resuming.

Every finished point is written at once to ``DIR/points/<spec hash>.json``;
a re-run skips the points whose hash is already there, so an interrupted
sweep resumes where it stopped (a point that failed is tried again). The
table (``sweep.csv``, ``sweep.parquet`` with pyarrow) and the report
(``sweep.html``) are rewritten from all the points at the end.

Execution engines are off the shelf: :class:`concurrent.futures.ProcessPoolExecutor`
with the ``spawn`` start method (workers import pidsynth afresh, safe with
every solver library), or a Dask :class:`distributed.Client` -- on a
:class:`distributed.LocalCluster` it starts, or on an existing scheduler at
``tcp://HOST:PORT`` (pidsynth must be importable on its workers).
"""

from __future__ import annotations

import json
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pidsynth.errors import NotApplicableError
from pidsynth.results import write_atomic
from pidsynth.sweep.expand import SweepPoint, expand_sweep
from pidsynth.sweep.points import PointResult, point_from_dict, point_to_dict, run_job
from pidsynth.sweep.report import write_sweep_report
from pidsynth.sweep.schema import Sweep
from pidsynth.sweep.table import table_columns, table_rows, write_csv, write_parquet
from pidsynth.workers import WORKERS_VARIABLE

__all__ = ["SweepResult", "read_done", "run_sweep"]

Progress = Callable[[str], None]


@dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    points
        Every point's result, by index.
    skipped
        How many points were already done in the directory (resumed, not run).
    csv, parquet, html
        The files written (``parquet`` None without pyarrow).
    """

    points: tuple[PointResult, ...]
    skipped: int
    csv: Path
    parquet: Path | None
    html: Path | None

    @property
    def failed(self) -> tuple[PointResult, ...]:
        """Points without a verified design (an error or a solver failure)."""
        return tuple(p for p in self.points if not p.finished)


def read_done(out_dir: Path) -> dict[str, PointResult]:
    """Points already finished in ``out_dir`` (by spec hash); unreadable records are ignored."""
    done: dict[str, PointResult] = {}
    folder = Path(out_dir) / "points"
    if not folder.is_dir():
        return done
    for file in sorted(folder.glob("*.json")):
        try:
            point = point_from_dict(json.loads(file.read_text(encoding="utf-8")))
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if point.finished and file.stem == point.spec_hash:
            done[point.spec_hash] = point
    return done


def _job(point: SweepPoint) -> tuple[str, int, str, dict[str, Any], str]:
    return (point.text or "", point.index, point.base, point.values, point.spec_hash)


def _serial(jobs: list[tuple]) -> Iterator[PointResult]:
    for job in jobs:
        yield run_job(job)


def _serial_warm(jobs: list[tuple]) -> Iterator[PointResult]:
    """Run the points in order, each also started from the previous finished point's gains (same base).

    The neighbour's gains go into the point's spec as every loop's stored ``gains``, which the synthesis
    always solves as the start ``stored``; the point keeps the hash of its own spec (the start is not part
    of the problem), so a resumed sweep skips it all the same.
    """
    previous: dict[str, PointResult] = {}
    for job in jobs:
        text, index, base, values, digest = job
        neighbour = previous.get(base)
        if neighbour is not None and neighbour.gains:
            text = _with_start(text, neighbour)
        result = run_job((text, index, base, values, digest))
        if result.finished and result.gains:
            previous[base] = result
        yield result


def _with_start(text: str, neighbour: PointResult) -> str:
    """The spec text with the neighbour's gains stored in every loop (unchanged when the loops differ)."""
    data = json.loads(text)
    loops = data.get("controller", {}).get("loops") or []
    if len(loops) != len(neighbour.gains):
        return text
    for loop, gains in zip(loops, neighbour.gains):
        structure = str(loop.get("structure", "pid"))
        stored = {"kp": gains.kp}
        if "i" in structure:
            stored["ki"] = gains.ki
        if "d" in structure:
            stored.update(kd=gains.kd, tf=gains.tf)
        loop["gains"] = stored
    return json.dumps(data)


def _pool(jobs: list[tuple], workers: int) -> Iterator[PointResult]:
    context = multiprocessing.get_context("spawn")
    # One BLAS thread per worker: the workers already fill the cores, and each worker's numpy would
    # otherwise start a thread per core (measured: no speed-up at all with 2 workers on 2 cores). A
    # spawned worker reads its environment at start-up, which happens during the submits below. For the
    # same reason a point does not fork worker processes of its own there (pidsynth.workers).
    saved = {key: os.environ.get(key) for key in (*_BLAS_THREADS, WORKERS_VARIABLE)}
    os.environ.update(dict.fromkeys((*_BLAS_THREADS, WORKERS_VARIABLE), "1"))
    try:
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = [pool.submit(run_job, job) for job in jobs]
            _restore(saved)
            for future in as_completed(futures):
                yield future.result()
    finally:
        _restore(saved)


_BLAS_THREADS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _restore(saved: dict[str, str | None]) -> None:
    for key, value in saved.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


def _dask(jobs: list[tuple], scheduler: str, workers: int) -> Iterator[PointResult]:
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=max(workers, 1), threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler, timeout="30s")
    try:
        futures = [client.submit(run_job, job, pure=False) for job in jobs]
        for future in as_completed(futures):
            yield future.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _engine(jobs: list[tuple], workers: int, scheduler: str | None) -> Iterable[PointResult]:
    if scheduler is not None and scheduler != "local" and "://" not in scheduler:
        raise NotApplicableError(
            f"--scheduler: expected 'local' or a Dask scheduler address such as tcp://HOST:8786, found {scheduler!r}"
        )
    if workers < 1:
        raise NotApplicableError(f"--workers: expected at least 1 worker, found {workers}")
    if not jobs:
        return iter(())
    if scheduler is not None:
        return _dask(jobs, scheduler, workers)
    if workers == 1 or len(jobs) <= 1:
        return _serial(jobs)
    return _pool(jobs, min(workers, len(jobs)))


def _save(out_dir: Path, point: PointResult) -> None:
    write_atomic(
        out_dir / "points" / f"{point.spec_hash}.json",
        json.dumps(point_to_dict(point), indent=1, allow_nan=False) + "\n",
    )


def run_sweep(
    sweep: Sweep,
    out_dir: str | Path,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    progress: Progress | None = None,
    report: bool = True,
) -> SweepResult:
    """Run every point not yet done in ``out_dir`` and write the table and report.

    Parameters
    ----------
    sweep
        From :func:`~pidsynth.sweep.load_sweep`.
    out_dir
        The sweep directory (created).
    workers
        Local worker processes (1: in this process); with ``scheduler="local"``
        the number of Dask workers (default 1 there too).
    scheduler
        None for local execution, ``"local"`` for a Dask ``LocalCluster``, or
        a scheduler address (``tcp://HOST:PORT``).
    progress
        Receives one line per point done: ``[n/N] point i: status ... in t s``.
    report
        Also write ``sweep.html``.

    Returns
    -------
    SweepResult
    """
    say = progress or (lambda _line: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    points = expand_sweep(sweep)
    done = read_done(out)
    results: dict[int, PointResult] = {}
    jobs_by_hash: dict[str, list[SweepPoint]] = {}
    skipped = 0
    for point in points:
        if point.error is not None:
            results[point.index] = PointResult(
                index=point.index,
                base=point.base,
                values=point.values,
                spec_hash=point.spec_hash,
                status="failed",
                error=point.error,
            )
        elif point.spec_hash in done:
            results[point.index] = replace(
                done[point.spec_hash], index=point.index, base=point.base, values=point.values
            )
            skipped += 1
        else:
            jobs_by_hash.setdefault(point.spec_hash, []).append(point)
    total = len(points)
    count = len(results)
    for k, known in enumerate(sorted(results.values(), key=lambda p: p.index), 1):
        note = "resumed" if known.finished else "invalid spec"
        say(f"[{k}/{total}] point {known.index}: {known.status} ({note})" + (f": {known.error}" if known.error else ""))
    jobs = [_job(group[0]) for group in jobs_by_hash.values()]
    serial = scheduler is None and workers <= 1
    if sweep.warm_start and not serial:
        say("warm start applies to serial runs only: the points run independently on the workers")
    engine = _serial_warm(jobs) if sweep.warm_start and serial else _engine(jobs, workers, scheduler)
    for result in engine:
        if result.finished:
            _save(out, result)
        for twin in jobs_by_hash[result.spec_hash]:
            results[twin.index] = replace(result, index=twin.index, base=twin.base, values=twin.values)
            count += 1
            objective = f", objective {result.objective:.6g}" if result.objective is not None else ""
            error = f": {result.error}" if result.error else ""
            say(
                f"[{count}/{total}] point {twin.index}: {result.status}{objective} in {result.time_s or 0:.2f} s{error}"
            )
    ordered = tuple(results[i] for i in sorted(results))
    swept = [axis.path for axis in sweep.axes]
    columns = table_columns(ordered, swept)
    rows = table_rows(ordered, columns)
    csv_path = write_csv(out / "sweep.csv", rows, columns)
    parquet_path = write_parquet(out / "sweep.parquet", rows, columns)
    html_path = None
    if report:
        html_path = write_sweep_report(sweep, ordered, out)
    return SweepResult(points=ordered, skipped=skipped, csv=csv_path, parquet=parquet_path, html=html_path)
