"""Benchmark: the convex–concave design against the NLP (max ki, Ms <= 1.4) on the whole test batch.

Run by hand::

    python benchmarks/bench_convex.py                   # PI on all plants
    python benchmarks/bench_convex.py --structure pid   # PID (N = 10)
    python benchmarks/bench_convex.py --subset          # the representative handful

Both designs are measured by pidsynth's independent verifier on the same
problem (Ms on a dense grid, IAE of a unit load step at the plant input with
r = 0). Columns: iterations and seconds of each method (the convex design's
wall time; IPOPT's own time and the NLP's wall time with its starts and
verification), ki, Ms, IAE, and the ratio of the two ki.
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
    parser.add_argument("--structure", choices=("pi", "pid"), default="pi")
    parser.add_argument("--ms", type=float, default=1.4)
    parser.add_argument("--subset", action="store_true")
    parser.add_argument("--out", default=None, help="also write convex-<structure>.csv/.json into this directory")
    args = parser.parse_args(argv)

    from pathlib import Path

    from pidsynth.batches.convex_vs_nlp import (
        compare_convex_nlp,
        comparison_csv,
        comparison_json,
        format_comparison_table,
    )
    from pidsynth.plant.batches import amigo_test_batch
    from pidsynth.results import write_atomic

    t0 = time.perf_counter()
    rows = compare_convex_nlp(
        amigo_test_batch(subset=args.subset),
        structure=args.structure,
        ms=args.ms,
        progress=lambda m: print(m, file=sys.stderr, flush=True),
    )
    print(f"\n== {args.structure.upper()}, Ms <= {args.ms:g} ({time.perf_counter() - t0:.1f} s) ==")
    print(format_comparison_table(rows), flush=True)
    if args.out:
        write_atomic(Path(args.out) / f"convex-{args.structure}.csv", comparison_csv(rows))
        write_atomic(Path(args.out) / f"convex-{args.structure}.json", comparison_json(rows, ms=args.ms))
    return 0 if all(r.convex_met and r.nlp_met for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
