"""Benchmark: the minimum-IAE load-disturbance PI and PID (Ms <= 1.4) against AMIGO on the whole test batch.

Run by hand::

    python benchmarks/bench_amigo.py                 # PI and PID on all plants
    python benchmarks/bench_amigo.py --structure pi  # PI only
    python benchmarks/bench_amigo.py --subset        # the representative handful

Every controller (the optimum and AMIGO's) is measured by pidsynth's
independent verifier on the same problem: IAE of a unit load step at the plant
input with r = 0, Ms on a dense grid. Timings are wall-clock seconds per plant
(design and verification) in this one process.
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--structure", choices=("pi", "pid", "both"), default="both")
    parser.add_argument("--ms", type=float, default=1.4)
    parser.add_argument("--subset", action="store_true")
    parser.add_argument("--out", default=None, help="also write amigo-<structure>.csv/.json into this directory")
    args = parser.parse_args(argv)

    from pathlib import Path

    from pidsynth.batches.amigo import (
        format_amigo_table,
        rows_csv,
        rows_json,
        run_amigo_batch,
    )
    from pidsynth.results import write_atomic

    structures = ("pi", "pid") if args.structure == "both" else (args.structure,)
    ok = True
    for structure in structures:
        t0 = time.perf_counter()
        rows = run_amigo_batch(
            structure=structure,
            ms=args.ms,
            subset=args.subset,
            progress=lambda m: print(m, file=sys.stderr, flush=True),
        )
        print(f"\n== {structure.upper()}, Ms <= {args.ms:g} ({time.perf_counter() - t0:.1f} s) ==")
        print(format_amigo_table(rows), flush=True)
        if args.out:
            write_atomic(Path(args.out) / f"amigo-{structure}.csv", rows_csv(rows))
            write_atomic(Path(args.out) / f"amigo-{structure}.json", rows_json(rows, ms=args.ms))
        ok &= all(r.met for r in rows) and all(r.no_worse is not False for r in rows)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
