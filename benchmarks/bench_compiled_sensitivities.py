"""Benchmark: the stage's trajectory Jacobian, unrolled SX (as the NLP does it) against a compiled step.

Run by hand (needs a C compiler for CasADi's JIT, ``gcc`` by default)::

    python benchmarks/bench_compiled_sensitivities.py
    python benchmarks/bench_compiled_sensitivities.py --compiler clang --flags -O1

The NLP's constraint Jacobian is dominated by the derivative of the simulated
outputs and controls with respect to the gains: one forward sweep per gain
through the simulation unrolled as an SX graph, evaluated by CasADi's virtual
machine. The alternative measured here is one small step function that
advances the closed-loop state *and* its forward sensitivities (dz/dθ) by
one sample, with the controller coefficients and their gain derivatives as
inputs, repeated over the horizon by ``mapaccum`` and JIT-compiled. Both give
the same matrix; the script checks that before it reports times.

This is a measurement for a possible change of the NLP's evaluation, not a
code path of pidsynth.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np


def _stage():
    from pidsynth.pipeline import problem_from_spec
    from pidsynth.spec import load_spec, packaged_spec_path
    from pidsynth.synthesis.nlp import make_scaling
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


def _sensitivity_step(problem, scaling):
    """The one-sample step of state and sensitivities, and the coefficient map theta -> (p, dp/dtheta)."""
    import casadi as ca

    from pidsynth.synthesis.nlp import (
        _controller_coefficients,
        _sparse,
        controller_sample,
    )

    theta = ca.SX.sym("theta", scaling.size)
    symbolic = _controller_coefficients(problem, scaling.gains_symbolic(theta, problem))
    flat = [c for loop in symbolic for part in loop for c in part]
    p = ca.SX.sym("p", len(flat))
    coefficients = ca.Function("coefficients", [theta], [ca.vertcat(*[ca.SX(c) if isinstance(c, float) else c for c in flat])])
    # the same coefficients as symbols: (br, by, a) per loop, in order
    index = iter(range(len(flat)))
    loops = [tuple([p[next(index)] for _ in part] for part in loop) for loop in symbolic]

    plant = problem.plant.discretize(problem.step)
    A, B, C = (ca.DM(_sparse(np.asarray(M))) for M in (plant.A, plant.B, plant.C))
    n, m = plant.nstates, plant.ninputs
    orders = [len(a) - 1 for _, _, a in loops]
    nz, nl = n + sum(orders), len(problem.loops)
    z, r, d = ca.SX.sym("z", nz), ca.SX.sym("r", nl), ca.SX.sym("d", m)
    x = z[:n]
    y = ca.mtimes(C, x)
    offsets = np.cumsum([n, *orders])
    w = [[z[offsets[i] + j] for j in range(orders[i])] for i in range(nl)]
    u, w_next = controller_sample(problem, loops, y, r, w)  # the NLP's own recurrence step
    u = ca.vertcat(*[ca.SX(ui) if isinstance(ui, float) else ui for ui in u])
    z_next = ca.vertcat(ca.mtimes(A, x) + ca.mtimes(B, u + d), *[wi for loop_w in w_next for wi in loop_w])
    out = ca.vertcat(y, u)

    s = ca.SX.sym("s", nz, scaling.size)
    dp = ca.SX.sym("dp", len(flat), scaling.size)
    s_next = ca.mtimes(ca.jacobian(z_next, z), s) + ca.mtimes(ca.jacobian(z_next, p), dp)
    d_out = ca.mtimes(ca.jacobian(out, z), s) + ca.mtimes(ca.jacobian(out, p), dp)
    step = ca.Function("sensitivity_step", [ca.horzcat(z, s), ca.vertcat(r, d), ca.horzcat(p, dp)],
                       [ca.horzcat(z_next, s_next), ca.horzcat(out, d_out)])
    return step, coefficients, nz, nl, m


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compiler", default="gcc", help="C compiler for CasADi's JIT (default gcc)")
    parser.add_argument("--flags", default="-O2", help="compiler flags (default -O2)")
    parser.add_argument("--calls", type=int, default=100, help="evaluations per timing")
    args = parser.parse_args(argv)

    import casadi as ca

    from pidsynth.synthesis.nlp import build_symbolic_loop, frequency_grid

    problem, scaling, theta0 = _stage()
    N = problem.samples
    theta = ca.SX.sym("theta", scaling.size)
    t0 = time.perf_counter()
    sym = build_symbolic_loop(problem, scaling, frequency_grid(problem, problem.solver.frequency_points), theta)
    trajectories = ca.vertcat(*[ca.vec(ca.vertcat(sym.y[sc.name], sym.u[sc.name])) for sc in problem.scenarios])
    unrolled = ca.Function("unrolled_jacobian", [theta], [ca.jacobian(trajectories, theta)])
    build_unrolled = time.perf_counter() - t0

    step, coefficients, nz, nl, m = _sensitivity_step(problem, scaling)
    over_horizon = step.mapaccum("over_horizon", N, [0], [0])
    th = ca.MX.sym("theta", scaling.size)
    p = coefficients(th)
    blocks = ca.repmat(ca.horzcat(p, ca.jacobian(p, th)), 1, N)
    outputs = []
    for sc in problem.scenarios:
        signals = problem.scenario_signals(sc)
        inputs = np.vstack([np.broadcast_to(np.asarray(signals.r, float).reshape(nl, -1), (nl, N)),
                            np.broadcast_to(np.asarray(signals.d, float).reshape(m, -1), (m, N))])
        _, per_sample = over_horizon(ca.DM.zeros(nz, 1 + scaling.size), ca.DM(inputs), blocks)
        outputs.append(per_sample)
    with tempfile.TemporaryDirectory() as scratch:  # the generated C and the library stay out of the cwd
        t0 = time.perf_counter()
        try:
            compiled = ca.Function("compiled_sensitivities", [th], outputs,
                                   {"jit": True, "compiler": "shell", "jit_temp_suffix": True,
                                    "jit_name": "sensitivities",
                                    "jit_options": {"compiler": args.compiler, "flags": args.flags.split(),
                                                    "directory": scratch + os.sep, "verbose": False}})
            compiled(theta0)
        except RuntimeError as exc:
            parser.exit(2, f"error: the JIT compile with {args.compiler!r} failed "
                           f"({str(exc).strip().splitlines()[-1]}); install a C compiler or pass --compiler\n")
        build_compiled = time.perf_counter() - t0
        blocks_at = [np.asarray(block) for block in compiled(theta0)]
        t_compiled = _per_call(compiled, theta0, args.calls)
        del compiled  # CasADi removes its files when the function goes

    # the compiled blocks are [out, d out / d theta] per sample; lay them out as the unrolled Jacobian's rows
    nth = scaling.size
    nout = sym.y[problem.scenarios[0].name].shape[0] + m
    rows = []
    for block in blocks_at:
        a = block.reshape(nout, 1 + nth, N, order="F")[:, 1:, :]
        rows.append(a.transpose(2, 0, 1).reshape(N * nout, nth))
    mine = np.concatenate(rows)
    reference = np.asarray(unrolled(theta0))
    error = float(np.max(np.abs(mine - reference)) / max(np.max(np.abs(reference)), 1e-300))
    if not error < 1e-9:
        parser.exit(1, f"error: the compiled sensitivities differ from the unrolled Jacobian (relative {error:.2e})\n")

    t_unrolled = _per_call(unrolled, theta0, args.calls)
    print(f"stage: {len(problem.loops)} loops, {N} samples x {len(problem.scenarios)} scenarios, "
          f"{nth} gains, {nz} closed-loop states")
    print(f"  unrolled SX Jacobian (the NLP's way): {t_unrolled * 1e3:.3f} ms per call "
          f"({unrolled.n_instructions()} instructions; built in {build_unrolled:.2f} s)")
    print(f"  compiled sensitivity step x {N} ({args.compiler} {args.flags}): {t_compiled * 1e3:.3f} ms per call "
          f"(step {step.n_instructions()} instructions; compiled in {build_compiled:.2f} s)")
    print(f"  ratio {t_unrolled / t_compiled:.2f}x; the two agree to {error:.1e} (relative)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
