"""Benchmark: dead-time members of the AMIGO batch as ordinary specs, against the dedicated design.

Run by hand::

    python benchmarks/bench_amigo_spec.py                # the dead-time members of the test subset
    python benchmarks/bench_amigo_spec.py --members G2:0.1 G1:1
    python benchmarks/bench_amigo_spec.py --all --out amigo-spec.csv   # every member of the batch

Each member (``e^{-s}/(1+sT)``, ``e^{-s}/(1+sT)^2``, ``e^{-sL}/(s(1+(1-L)s))``) is written as a YAML
spec (transfer function with its exact dead time, a unit load step at the plant input, minimum IAE,
Ms <= 1.4, PI or PID with N = 10) and run the way ``pidsynth run`` runs it (load_spec, run_spec),
continuous and sampled at L/10 (L the dead time; for a member without one, the apparent dead time of
its tangent FOPDT fit, as AMIGO reads it; where the horizon would then hold more than the 20000
samples a spec may have, horizon/19999). The reference is
``pidsynth.synthesis.load_disturbance.tune_load_disturbance`` on the same plant, structure, sample time
and horizon, verified by the same verifier, run in the same process right after. Printed per run: the
whole synthesis' wall time and the dedicated design's, both verified IAEs and their ratio, and whether
Ms <= 1.4 holds. The first run of the process includes the imports' and the first solver's set-up.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

if "PIDSYNTH_CACHE_DIR" not in os.environ:
    os.environ["PIDSYNTH_CACHE_DIR"] = tempfile.mkdtemp(prefix="pidsynth-bench-")
    atexit.register(shutil.rmtree, os.environ["PIDSYNTH_CACHE_DIR"], True)

import argparse
import csv
import time
from pathlib import Path

DEFAULT_MEMBERS = ("G1:0.1", "G1:1", "G1:10", "G2:0.1", "G2:1", "G6:0.5")

SPEC = """\
schema: 1
name: {name}
plant:
  transfer_function: {{num: {num}, den: {den}, delay: {delay} s}}
{sample_time}controller:
  method: tustin
  loops:
    - {{output: 0, structure: {structure}{filter}}}
scenarios:
  - {{name: load, type: load_step, input: 0, size: 1}}
horizon: {horizon} s
objective:
  type: iae
  scenarios: [load]
requirements:
  - {{type: stability, min_decay_rate: 0}}
  - {{type: ms, limit: 1.4}}
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", nargs="*", default=list(DEFAULT_MEMBERS), help="FAMILY:VALUE, e.g. G2:0.1")
    parser.add_argument("--all", action="store_true", help="every member of the batch (97 plants, 388 runs)")
    parser.add_argument("--structure", choices=("pi", "pid", "both"), default="both")
    parser.add_argument("--out", default=None, help="also write one CSV row per run to this file (as each ends)")
    args = parser.parse_args(argv)

    from pidsynth.pipeline import run_spec
    from pidsynth.plant.batches import FAMILIES, batch_plant
    from pidsynth.plant.identify import identify_plant_fopdt
    from pidsynth.spec import load_spec
    from pidsynth.synthesis.load_disturbance import default_horizon, tune_load_disturbance

    print("member | structure | sample time | spec run | dedicated | IAE (run) | IAE (dedicated) | ratio | Ms <= 1.4")
    members = (
        [(f, v) for f, (_, values) in FAMILIES.items() for v in values]
        if args.all
        else [(m.split(":")[0], float(m.split(":")[1])) for m in args.members]
    )
    structures = ("pi", "pid") if args.structure == "both" else (args.structure,)
    if args.out:
        Path(args.out).write_text("", encoding="utf-8")  # (rows are appended as the runs finish)
    worst, slowest = 0.0, 0.0
    with tempfile.TemporaryDirectory() as folder:
        for family, value in members:
            bp = batch_plant(family, value)
            num, den = (list(map(float, v)) for v in bp.plant.tf())
            delay = bp.plant.total_delay(0, 0)
            apparent = delay if delay > 0 else identify_plant_fopdt(bp.plant).L
            horizon = default_horizon(bp.plant)
            for structure in structures:
                # (a spec holds at most 20000 samples: a lag-dominated member's long horizon raises its sample time)
                for dt in (None, max(apparent / 10, horizon / 19999)):
                    text = SPEC.format(
                        name=bp.label.replace(" ", "-").replace("=", ""),
                        num=num,
                        den=den,
                        delay=delay,
                        sample_time="" if dt is None else f"sample_time: {dt} s\n",
                        structure=structure,
                        filter=", derivative_filter: {ratio: 10}" if structure == "pid" else "",
                        horizon=horizon,
                    )
                    path = Path(folder) / "member.pidsynth.yaml"
                    path.write_text(text, encoding="utf-8")
                    t0 = time.perf_counter()
                    result = run_spec(load_spec(path))
                    wall = time.perf_counter() - t0
                    ms = next(r for r in result.verdict.requirements if r.requirement.kind == "ms")
                    t0 = time.perf_counter()
                    dedicated = tune_load_disturbance(bp.plant, structure=structure, dt=dt, horizon=horizon)
                    dedicated_wall = time.perf_counter() - t0
                    reference = dedicated.iae
                    ratio = result.verdict.objective / reference
                    worst, slowest = max(worst, ratio), max(slowest, wall)
                    _append_row(
                        args.out,
                        {
                            "member": bp.label,
                            "structure": structure,
                            "sample_time_s": "" if dt is None else f"{dt:.6g}",
                            "spec_run_s": f"{wall:.3f}",
                            "dedicated_s": f"{dedicated_wall:.3f}",
                            "iae_run": f"{result.verdict.objective:.6g}",
                            "iae_dedicated": f"{reference:.6g}",
                            "ratio": f"{ratio:.5f}",
                            "ms": f"{ms.measured:.5f}",
                            "met": result.verdict.met,
                        },
                    )
                    print(
                        f"{bp.label:10s} | {structure:3s} | {'continuous' if dt is None else f'{dt:g} s':10s} | "
                        f"{wall:6.2f} s | {dedicated_wall:6.2f} s | "
                        f"{result.verdict.objective:9.4g} | {reference:9.4g} | {ratio:6.4f} | "
                        f"{'yes' if ms.met else 'NO'} ({ms.measured:.4f})",
                        flush=True,
                    )
    print(f"worst IAE ratio {worst:.4f}, slowest spec run {slowest:.2f} s")
    return 0


def _append_row(path: str | None, row: dict[str, object]) -> None:
    """One run's row, appended as it finishes (an interrupted run keeps what it measured)."""
    if path is None:
        return
    fresh = not Path(path).exists() or Path(path).stat().st_size == 0
    with open(path, "a", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(row))
        if fresh:
            writer.writeheader()
        writer.writerow(row)


if __name__ == "__main__":
    raise SystemExit(main())
