"""Benchmark: the stage's trajectory Jacobian, compiled step (the NLP's default) against the unrolled SX graph.

Run by hand (needs a C compiler, ``gcc`` by default or ``$CC``)::

    python benchmarks/bench_compiled_sensitivities.py

The NLP's constraint Jacobian is the trajectories' Jacobian dY/dtheta mapped
through the (sparse) rows. With a C compiler, pidsynth gets it from one small
step function that advances the closed-loop state and its forward
sensitivities by one sample, repeated over the horizon by ``mapaccum`` and
compiled (:func:`pidsynth.synthesis.nlp.trajectories.build_trajectories`).
Without one, from the simulation unrolled into one SX graph
(:func:`~pidsynth.synthesis.nlp.trajectories.unrolled_trajectories`). This script
checks that the two give the same values and Jacobian, then times both.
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


def _stage():
    from pidsynth.pipeline import problem_from_spec
    from pidsynth.spec import load_spec, packaged_spec_path
    from pidsynth.synthesis.nlp.solver import make_scaling
    from pidsynth.synthesis.starts import classical_starts, stabilize_start

    problem = problem_from_spec(load_spec(packaged_spec_path()))
    start = stabilize_start(problem, next(s for s in classical_starts(problem) if s.name == "pole-placement"))
    scaling = make_scaling(problem, list(start.gains))
    return problem, scaling, scaling.theta(list(start.gains))


def _per_call(function, argument, calls: int) -> float:
    function(argument)
    t0 = time.perf_counter()
    for _ in range(calls):
        function(argument)
    return (time.perf_counter() - t0) / calls


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=100, help="evaluations per timing")
    args = parser.parse_args(argv)

    import casadi as ca

    from pidsynth.errors import SolverError
    from pidsynth.synthesis.nlp.trajectories import (
        build_trajectories,
        unrolled_trajectories,
    )

    problem, scaling, theta0 = _stage()
    t0 = time.perf_counter()
    unrolled = unrolled_trajectories(problem, scaling)
    build_unrolled = time.perf_counter() - t0
    t0 = time.perf_counter()
    try:
        compiled = build_trajectories(problem, scaling, "always")
    except SolverError as exc:
        parser.exit(2, f"error: {exc}\n")
    build_compiled = time.perf_counter() - t0

    theta = ca.MX.sym("theta", scaling.size)
    timings, values = {}, {}
    for label, traj in (("unrolled", unrolled), ("compiled", compiled)):
        y = traj.function(theta)
        both = ca.Function(f"{label}_jacobian", [theta], [y, ca.jacobian(y, theta)])
        values[label] = [np.asarray(v) for v in both(theta0)]
        jacobian = ca.Function(f"{label}_jacobian_only", [theta], [ca.jacobian(y, theta)])
        timings[label] = (_per_call(traj.function, theta0, args.calls), _per_call(jacobian, theta0, args.calls))
    errors = [
        float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))
        for a, b in zip(values["compiled"], values["unrolled"])
    ]
    if not max(errors) < 1e-9:
        parser.exit(1, f"error: the compiled trajectories differ from the unrolled ones (relative {max(errors):.2e})\n")

    print(
        f"stage: {len(problem.loops)} loops, {problem.samples} samples x {len(problem.scenarios)} scenarios, "
        f"{scaling.size} gains, {compiled.size} trajectory values"
    )
    for label, build in (("unrolled SX graph", build_unrolled), ("compiled step", build_compiled)):
        key = label.split()[0]
        print(
            f"  {label}: Y {timings[key][0] * 1e3:.3f} ms, dY/dtheta {timings[key][1] * 1e3:.3f} ms per call "
            f"(built in {build:.2f} s)"
        )
    print(
        f"  Jacobian ratio {timings['unrolled'][1] / timings['compiled'][1]:.2f}x; "
        f"the two agree to {max(errors):.1e} (relative)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
