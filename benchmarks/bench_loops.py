"""Benchmark: build and whole synthesis against the number of loops, up to 20.

Run by hand::

    python benchmarks/bench_loops.py                 # 1, 3, 6, 9, 12, 15, 18 and 20 loops
    python benchmarks/bench_loops.py --loops 3 20    # chosen sizes

The plant is a chain of first-order channels with 0.1 s dead time, each
coupled 20 % to its neighbours within blocks of 3 (the blocks do not
interact), PI loops sampled at 40 ms, one reference step per loop, minimum
IAE subject to overshoot <= 5 % and Ms <= 1.6, AMIGO start. For each size:
the NLP's model build (symbolic loop and compiled simulation), and the whole
synthesis as ``pidsynth run`` does it (starts, baselines verified, solves,
grid rounds), each wall-clock in this one process, with the figure per loop and its ratio to the
first size's per-loop figure (1.0 throughout would be linear growth).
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
import time

import numpy as np


def block_problem(n: int):
    """The block-coupled chain of ``n`` loops."""
    from pidsynth.constraints.frequency_domain import SensitivityPeak
    from pidsynth.constraints.time_domain import Overshoot
    from pidsynth.plant.lti import Plant
    from pidsynth.problem import LoopConfig, Objective, Problem, Scenario, SolverOptions

    A = -np.diag(1.0 + 0.2 * np.arange(n))
    neighbour = np.eye(n, k=1)
    for i in range(2, n - 1, 3):
        neighbour[i, i + 1] = 0.0  # no coupling across blocks
    B = np.eye(n) + 0.2 * (neighbour + neighbour.T)
    plant = Plant(A, B, np.eye(n), np.zeros((n, n)), input_delay=(0.1,) * n)
    loops = tuple(LoopConfig(f"l{i}", i, i, "pi") for i in range(n))
    scenarios = tuple(Scenario(f"step-{i}", "reference_step", 1.0, loop=i) for i in range(n))
    return Problem(
        plant=plant,
        loops=loops,
        scenarios=scenarios,
        requirements=(Overshoot(0.05), SensitivityPeak(1.6)),
        objective=Objective(),
        horizon=8.0,
        dt=0.04,
        solver=SolverOptions(start_rules=("amigo",)),
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loops", type=int, nargs="*", default=[1, 3, 6, 9, 12, 15, 18, 20])
    args = parser.parse_args(argv)

    from pidsynth.synthesis.nlp.solver import SynthesisNLP
    from pidsynth.synthesis.starts import classical_starts, stabilize_start
    from pidsynth.synthesis.synthesize import synthesize

    print("loops | NLP build | whole synthesis | per loop | vs first | IPOPT | iterations | verified")
    first: float | None = None
    for n in args.loops:
        problem = block_problem(n)
        start = stabilize_start(problem, classical_starts(problem)[0])
        if start is None:
            print(f"{n:5d} | no stable start")
            continue
        t0 = time.perf_counter()
        SynthesisNLP(problem, list(start.gains), elastic=True)
        build = time.perf_counter() - t0
        t0 = time.perf_counter()
        result = synthesize(problem)
        whole = time.perf_counter() - t0
        first = first or whole / n
        print(
            f"{n:5d} | {build:7.2f} s | {whole:13.2f} s | {whole / n:6.2f} s | {whole / n / first:6.2f} | "
            f"{result.solver.solve_time_s:5.2f} s | "
            f"{result.solver.iterations:10d} | {result.status}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
