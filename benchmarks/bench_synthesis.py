"""Benchmark: pidsynth's NLP against a hand-made scipy baseline on the very same problem.

Run by hand::

    python benchmarks/bench_synthesis.py            # the default stage, DE baseline, scaling study
    python benchmarks/bench_synthesis.py --quick    # fewer DE generations, no scaling study

Both methods see the same plant (exact ZOH), the same simulator (the
verifier's numpy loop at the controller samples), the same requirements and
the same box of gains (a factor 30 around the start). The baseline is what a
user would write by hand: ``scipy.optimize.differential_evolution`` on the
IAE plus penalties for every violated requirement (the phase and gain margins
at their crossovers: pidsynth's ``stability_margins`` without refinement, on
the loop gain interpolated between grid points; they agree with
python-control's on the same frequency-response data). Both results are then
verified by pidsynth's independent verifier. Timings are wall-clock seconds in
this one process; the figure that matters is their ratio.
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
import math
import time

import numpy as np


def _stage_problem():
    from pidsynth.pipeline import problem_from_spec
    from pidsynth.spec import load_spec, packaged_spec_path

    return problem_from_spec(load_spec(packaged_spec_path()))


def _table(verdict) -> str:
    rows = []
    for r in verdict.requirements:
        req = r.requirement
        value = req.to_display(r.measured)
        rows.append(
            f"    {'PASS' if r.met else 'FAIL'} {r.name:18s} {r.loop or 'all'!s:6s} {r.scenario or ''!s:11s} "
            f"{value:10.4g} {req.unit:4s} {req.describe_limit()}"
        )
    return "\n".join(rows)


def run_pidsynth(problem, start):
    from pidsynth.synthesis.nlp.solver import SynthesisNLP
    from pidsynth.verification.robust import verify_gains

    t0 = time.perf_counter()
    nlp = SynthesisNLP(problem, list(start.gains), elastic=True)
    build = time.perf_counter() - t0
    sol = nlp.solve(list(start.gains))
    build += nlp.solver_build_time_s
    verdict, _ = verify_gains(problem, sol.gains)
    return sol, verdict, build


def _grid_margins(omega: np.ndarray, L: np.ndarray, dt: float | None) -> tuple[float, float]:
    """Phase margin (rad) and gain margin of a loop gain known on a grid, at its crossovers.

    pidsynth's own ``stability_margins`` without refinement (python-control's conventions), on L
    interpolated linearly in log omega between the grid points: no further evaluation of the loop.
    """
    from pidsynth.analysis.margins import LoopResponse, stability_margins

    x = np.log(omega)

    def evaluate(w: np.ndarray) -> np.ndarray:
        xw = np.log(np.asarray(w, dtype=float))
        return np.interp(xw, x, L.real) + 1j * np.interp(xw, x, L.imag)

    m = stability_margins(
        LoopResponse(evaluate, dt, (float(omega[0]), float(omega[-1]))), points=omega.size, refine=False
    )
    return math.radians(m.pm), m.gm


def run_differential_evolution(problem, start, *, generations: int, seed: int = 0):
    """The baseline: DE over log-gains with penalties, on the same simulator and requirements."""
    from scipy.optimize import differential_evolution

    from pidsynth.constraints.base import Evaluation, evaluate_requirements
    from pidsynth.constraints.frequency_domain import Stability
    from pidsynth.synthesis.nlp.solver import make_scaling
    from pidsynth.verification.objective import verified_objective
    from pidsynth.verification.robust import verify_gains
    from pidsynth.verification.simulate import (
        closed_loop_poles,
        loop_gains,
        plant_response,
        simulate_scenarios,
        verification_grid,
    )

    scaling = make_scaling(problem, list(start.gains))
    theta0 = scaling.theta(list(start.gains))
    bounds = [(t - math.log(30), t + math.log(30)) for t in theta0]
    omega = verification_grid(problem, problem.solver.frequency_points)
    requirements = [*problem.requirements, Stability(0.0)]
    plant_fr = plant_response(problem)
    names = [lp.name for lp in problem.loops]
    evaluations = 0

    def cost(theta: np.ndarray) -> float:
        nonlocal evaluations
        evaluations += 1
        gains = scaling.gains_numeric(theta, problem)
        poles, dt = closed_loop_poles(problem, gains)
        rho = float(np.max(np.abs(poles)))
        if rho >= 1:
            return 1e6 * rho
        responses = simulate_scenarios(problem, gains, oversample=1)
        with np.errstate(all="ignore"):
            s = 1.0 / (1.0 + loop_gains(problem, gains, omega, plant_fr))
        ev = Evaluation(
            problem=problem, responses=responses, omega=omega, sensitivity=s, loop_gain=None, poles=poles, dt=dt
        )
        penalty = 0.0
        for r in evaluate_requirements(requirements, ev):
            value = r.measured
            if r.name in ("phase_margin", "gain_margin"):
                # at the crossovers, interpolated between the grid points
                pm, gm = _grid_margins(omega, 1.0 / s[names.index(r.loop)] - 1.0, problem.dt)
                value = pm if r.name == "phase_margin" else gm
                if value < r.limit:
                    penalty += min((r.limit - value) / max(abs(r.limit), 1e-12), 1e3)
            elif not r.met:
                penalty += min(-r.margin / max(abs(r.limit), 1e-12), 1e3)
        return verified_objective(problem, ev, gains) + 1e2 * penalty

    t0 = time.perf_counter()
    res = differential_evolution(
        cost, bounds, seed=seed, maxiter=generations, popsize=15, tol=1e-8, polish=False, x0=theta0, updating="deferred"
    )
    elapsed = time.perf_counter() - t0
    gains = scaling.gains_numeric(res.x, problem)
    verdict, _ = verify_gains(problem, gains)
    return gains, verdict, elapsed, evaluations


def scaling_study() -> None:
    """Solve time against horizon samples (stage) and against the number of loops (block-coupled chain)."""
    # the block-coupled chain of benchmarks/bench_loops.py (this script's folder is on sys.path when run)
    from bench_loops import block_problem

    from pidsynth.synthesis.starts import classical_starts, stabilize_start
    from pidsynth.synthesis.synthesize import synthesize

    print("\nsolve time vs horizon samples (default stage):")
    base = _stage_problem()
    for horizon in (0.02, 0.04, 0.08):
        from dataclasses import replace

        problem = replace(base, horizon=horizon)
        start = stabilize_start(problem, next(s for s in classical_starts(problem) if s.name == "pole-placement"))
        sol, verdict, build = run_pidsynth(problem, start)
        print(
            f"  {problem.samples:5d} samples: solve {sol.solve_time_s:7.3f} s, {sol.iterations:4d} iterations, "
            f"build {build:6.2f} s, {'met' if verdict.met else 'not met'}"
        )

    print("\nsolve time vs loops (first-order channels, each coupled 20 % to its neighbours within blocks of 3):")
    for n in (1, 3, 6, 9):
        problem = block_problem(n)
        start = stabilize_start(problem, classical_starts(problem)[0])
        sol, verdict, build = run_pidsynth(problem, start)
        full = synthesize(problem)
        print(
            f"  {n} loops: solve {sol.solve_time_s:7.3f} s, {sol.iterations:4d} iterations, build {build:6.2f} s, "
            f"{'met' if verdict.met else 'not met'}; whole synthesis: solve {full.solver.solve_time_s:.3f} s "
            f"({full.solver.iterations} iterations, {full.solver.grid_rounds} grid rounds), {full.status}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10 DE generations and no scaling study")
    parser.add_argument("--generations", type=int, default=60)
    args = parser.parse_args()

    from pidsynth.synthesis.nlp.solver import SynthesisNLP
    from pidsynth.synthesis.start_search import rank_starts
    from pidsynth.synthesis.starts import classical_starts, stabilize_start
    from pidsynth.synthesis.synthesize import synthesize

    problem = _stage_problem()
    starts = [s for s in (stabilize_start(problem, st) for st in classical_starts(problem)) if s is not None]
    ranker = SynthesisNLP(problem, list(starts[0].gains), elastic=True)
    start = rank_starts(ranker, starts)[0]
    print(
        f"problem: {problem.name}, {len(problem.loops)} loops, {problem.samples} samples x "
        f"{len(problem.scenarios)} scenarios, start '{start.name}'"
    )

    sol, verdict, build = run_pidsynth(problem, start)
    print(
        f"\npidsynth NLP: solve {sol.solve_time_s:.3f} s wall ({sol.iterations} iterations), "
        f"model build {build:.2f} s (reported separately)"
    )
    print(f"  verified objective {verdict.objective:.6g}, {'all met' if verdict.met else 'NOT all met'}")
    print(_table(verdict))

    t0 = time.perf_counter()
    full = synthesize(problem)
    wall = time.perf_counter() - t0
    print(
        f"\nwhole synthesis as `pidsynth demo` runs it (two starts, dense-grid rounds, baselines verified): "
        f"{wall:.1f} s wall, IPOPT {full.solver.solve_time_s:.3f} s ({full.solver.iterations} iterations, "
        f"{full.solver.grid_rounds} grid rounds), winning start '{full.solver.start_point}'"
    )
    print(f"  verified objective {full.verdict.objective:.6g}, {full.status}")

    generations = 10 if args.quick else args.generations
    _gains, de_verdict, de_time, evaluations = run_differential_evolution(problem, start, generations=generations)
    print(
        f"\nscipy differential_evolution + penalties: {de_time:.2f} s wall ({evaluations} evaluations, "
        f"{generations} generations)"
    )
    print(f"  verified objective {de_verdict.objective:.6g}, {'all met' if de_verdict.met else 'NOT all met'}")
    print(_table(de_verdict))
    print(
        f"\nratio (DE wall / NLP solve wall): {de_time / sol.solve_time_s:.1f}x; "
        f"objective NLP/DE: {verdict.objective / de_verdict.objective:.3f}"
    )
    if not args.quick:
        scaling_study()


if __name__ == "__main__":
    main()
