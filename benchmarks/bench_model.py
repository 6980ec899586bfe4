"""Benchmark: equation-based plants (the ``model`` kind) against the numeric plant kinds, in one process.

Run by hand::

    python benchmarks/bench_model.py            # one fresh process: the first call, then warm calls
    python benchmarks/bench_model.py --repeat 20

What it measures, each as a ratio against a baseline run in the same process:

* model build + trim + linearization of the quadruple tank (``examples/quadruple_tank_*``), against
  building the same linear plant as a ``state_space`` spec (the numeric path every kind ends in);
* the stage written as equations (``pidsynth/data/xytheta-stage-model.yaml``) against the built-in
  ``xytheta_stage`` kind, plant build only (the synthesis is the same problem);
* the nonlinear verification of the tank's design per scenario, against the linear verification
  (:func:`pidsynth.verification.simulate.evaluate_design`) of the same design.

The first call of each is timed separately: it includes importing CasADi and building its functions.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def _time(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """(first call, median of the warm calls) in seconds."""
    start = time.perf_counter()
    fn()
    first = time.perf_counter() - start
    warm = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        warm.append(time.perf_counter() - start)
    return first, statistics.median(warm)


def _matrix(m: Any) -> str:
    return "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in m) + "]"


def _state_space_text(plant: Any) -> str:
    """The same linear plant as a ``state_space`` spec (the numeric path every plant kind ends in)."""
    matrices = "".join(f"    {name}: {_matrix(getattr(plant, name))}\n" for name in "ABCD")
    loops = "    - {output: 0, input: 0, structure: pi}\n    - {output: 1, input: 1, structure: pi}\n"
    return f"schema: 1\nplant:\n  state_space:\n{matrices}controller:\n  loops:\n{loops}horizon: 100 s\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=10)
    args = parser.parse_args(argv)

    from pidsynth.pipeline import nonlinear_check, problem_from_spec, run_spec
    from pidsynth.spec import build_plant, load_spec, packaged_spec_path, parse_spec
    from pidsynth.verification.simulate import evaluate_design

    tank_file = ROOT / "examples" / "quadruple_tank_minimum_phase.pidsynth.yaml"
    rows = []
    # the first call loads the spec and imports CasADi: what a fresh process pays
    model_first, model_warm = _time(lambda: build_plant(load_spec(tank_file)), args.repeat)
    tank = load_spec(tank_file)
    text = _state_space_text(build_plant(tank))
    numeric_first, numeric_warm = _time(lambda: build_plant(parse_spec(text, source="bench.yaml")), args.repeat)
    rows.append(("tank: load, build, trim, linearize", model_first, model_warm, numeric_first, numeric_warm))

    stage_model = load_spec(ROOT / "pidsynth" / "data" / "xytheta-stage-model.yaml")
    stage = load_spec(packaged_spec_path())
    first, warm = _time(lambda: build_plant(stage_model), args.repeat)
    base_first, base_warm = _time(lambda: build_plant(stage), args.repeat)
    rows.append(("stage: plant from the model file", first, warm, base_first, base_warm))

    result = run_spec(tank)
    problem = problem_from_spec(tank)
    scenarios = len(problem.scenarios)
    first, warm = _time(
        lambda: nonlinear_check(tank, result.problem, result.gains, result.verdict, result.evaluation), args.repeat
    )
    base_first, base_warm = _time(lambda: evaluate_design(problem, list(result.gains)), args.repeat)
    rows.append(
        (
            f"tank: nonlinear verification, per scenario ({scenarios})",
            first / scenarios,
            warm / scenarios,
            base_first / scenarios,
            base_warm / scenarios,
        )
    )

    header = ("first s", "warm s", "baseline first", "baseline warm", "ratio warm")
    print(f"{'what':48s} " + " ".join(f"{h:>14s}" for h in header))
    for name, f, w, bf, bw in rows:
        print(f"{name:48s} " + " ".join(f"{v:14.4f}" for v in (f, w, bf, bw, w / bw)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
