"""Benchmark: sweep points per second, serial against 2 workers (process pool and Dask LocalCluster).

Run by hand::

    python benchmarks/bench_sweep.py                # 12 points, serial / pool of 2 / Dask LocalCluster of 2
    python benchmarks/bench_sweep.py --workers 4    # more workers (the machine needs the cores)

The sweep is the example ``examples/sweeps/fopdt_pi.pidsynth.yaml`` (a sampled
PI loop on K e^{-s}/(s + 1), minimum IAE) with the Ms limit at 12 values from
1.3 to 2.0. Each engine runs into a fresh directory, so nothing is resumed.
Wall-clock time includes starting the workers (a spawned process imports
pidsynth and its solvers, about a second each) and writing the table and
report; the tables of all engines must agree (timings excepted). "mean point s"
is the average run time of one point inside its worker: when it grows with
the number of workers, the workers are competing for the CPUs.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

# builds are timed cold: a fresh folder for the compiled simulation libraries (not the user's cache)
if "PIDSYNTH_CACHE_DIR" not in os.environ:
    os.environ["PIDSYNTH_CACHE_DIR"] = tempfile.mkdtemp(prefix="pidsynth-bench-")
    atexit.register(shutil.rmtree, os.environ["PIDSYNTH_CACHE_DIR"], True)

import argparse
import sys
import time
from pathlib import Path

SWEEP = """\
schema: 1
name: bench-ms
base: {base}
sweep:
  requirements.ms.limit: {{range: [1.3, 2.0], samples: {points}}}
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=12)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)

    from pidsynth.sweep import TIMING_COLUMNS, load_sweep, run_sweep
    from pidsynth.sweep.table import read_csv

    base = Path(__file__).resolve().parent.parent / "examples" / "sweeps" / "fopdt_pi.pidsynth.yaml"
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "bench.sweep.yaml"
        path.write_text(SWEEP.format(base=base, points=args.points), encoding="utf-8")
        sweep = load_sweep(path)
        engines = [
            ("serial", {"workers": 1}),
            (f"process pool, {args.workers} workers", {"workers": args.workers}),
            (f"Dask LocalCluster, {args.workers} workers", {"workers": args.workers, "scheduler": "local"}),
        ]
        tables = []
        print(f"{args.points} points on {os.cpu_count()} CPUs (load average {os.getloadavg()[0]:.1f})")
        print(f"{'engine':34s} {'wall s':>8s} {'points/s':>9s} {'speed-up':>9s} {'mean point s':>13s}")
        serial = None
        for label, options in engines:
            out = Path(folder) / label.split(",")[0].replace(" ", "-")
            t0 = time.perf_counter()
            result = run_sweep(sweep, out, **options)
            wall = time.perf_counter() - t0
            serial = serial or wall
            times = [p.time_s for p in result.points if p.time_s is not None]
            mean = sum(times) / len(times) if times else float("nan")
            print(
                f"{label:34s} {wall:8.2f} {len(result.points) / wall:9.3f} {serial / wall:8.2f}x {mean:13.2f}",
                flush=True,
            )
            if result.failed:
                print(f"  {len(result.failed)} points failed: {result.failed[0].error}", file=sys.stderr)
            rows = read_csv(result.csv)
            tables.append([{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows])
        same = all(table == tables[0] for table in tables)
        print("tables agree (timings excepted)" if same else "TABLES DIFFER between engines")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
