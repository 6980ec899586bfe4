"""One BLAS thread while IPOPT solves: the count is set and put back."""

from __future__ import annotations

import ctypes
import os
import sys

import pytest

from pidsynth.synthesis.nlp.blas import casadi_openblas, single_blas_thread


class FakeOpenBLAS:
    def __init__(self, threads: int) -> None:
        self.threads = threads
        self.calls: list[int] = []

    def openblas_get_num_threads(self) -> int:
        return self.threads

    def openblas_set_num_threads(self, n: int) -> None:
        self.calls.append(n)
        self.threads = n


@pytest.mark.parametrize("before", [1, 2, 8])
def test_single_thread_inside_and_restored_after(before):
    lib = FakeOpenBLAS(before)
    with single_blas_thread(lib):
        assert lib.threads == 1
    assert lib.threads == before


def test_nested_solves_restore_once_at_the_outer_exit():
    lib = FakeOpenBLAS(4)
    with single_blas_thread(lib):
        with single_blas_thread(lib):
            assert lib.threads == 1
        assert lib.threads == 1  # the outer solve still runs
    assert lib.threads == 4
    assert lib.calls == [1, 4]


def test_restored_when_the_solve_raises():
    lib = FakeOpenBLAS(3)
    with pytest.raises(RuntimeError, match="solver failed"), single_blas_thread(lib):
        raise RuntimeError("solver failed")
    assert lib.threads == 3


def test_no_library_is_controlled_without_rtld_noload(monkeypatch):
    """Without RTLD_NOLOAD (Windows) the loaded copy cannot be told apart: nothing is controlled."""
    from pidsynth.synthesis.nlp import blas

    monkeypatch.setattr(blas, "_found", [])
    monkeypatch.delattr(blas.os, "RTLD_NOLOAD", raising=False)
    assert blas.casadi_openblas() is None
    with single_blas_thread():
        pass


def test_every_ipopt_call_of_a_solve_runs_on_one_thread(monkeypatch):
    """The NLP wraps each solver call: the count goes to 1 and back once per IPOPT run."""
    from pidsynth.constraints.time_domain import Overshoot
    from pidsynth.controller.gains import PIDGains
    from pidsynth.plant.lti import Plant
    from pidsynth.problem import (
        LoopConfig,
        Objective,
        Problem,
        Scenario,
        SolverOptions,
    )
    from pidsynth.synthesis.nlp import blas
    from pidsynth.synthesis.nlp.solver import SynthesisNLP

    fake = FakeOpenBLAS(2)
    monkeypatch.setattr(blas, "casadi_openblas", lambda: fake)
    problem = Problem(
        plant=Plant.from_tf([1.0], [1.0, 1.0], delay=1.0),
        loops=(LoopConfig("y", 0, 0, "pi"),),
        scenarios=(Scenario("step", "reference_step", 1.0, loop=0),),
        requirements=(Overshoot(0.05),),
        objective=Objective(),
        horizon=20.0,
        dt=0.05,
        solver=SolverOptions(),
    )
    start = [PIDGains(kp=0.3, ki=0.3)]
    nlp = SynthesisNLP(problem, start)
    calls = []
    original = nlp._make_solver

    def counting(*args, **kwargs):
        solver, order = original(*args, **kwargs)

        def run(**inputs):
            calls.append(fake.threads)  # the count while IPOPT runs
            return solver(**inputs)

        run.size_in = solver.size_in
        run.stats = solver.stats
        return run, order

    monkeypatch.setattr(nlp, "_make_solver", counting)
    nlp.solve(start)
    assert calls and all(threads == 1 for threads in calls)
    assert fake.threads == 2
    assert fake.calls == [1, 2] * len(calls)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RTLD_NOLOAD and sonames: checked on Linux")
def test_the_controlled_library_is_the_one_mumps_loaded():
    import casadi as ca

    x = ca.SX.sym("x")
    ca.nlpsol("s", "ipopt", {"x": x, "f": x**2}, {"ipopt": {"sb": "yes", "print_level": 0}, "print_time": False})
    lib = casadi_openblas()
    if lib is None:
        pytest.skip("this CasADi build has no bundled OpenBLAS")
    # the copy MUMPS links against, by its soname, among the loaded libraries
    soname = os.path.join(os.path.dirname(ca.__file__), "libcasadi-tp-openblas.so.0")
    if not os.path.exists(soname):
        pytest.skip("this CasADi build names its OpenBLAS differently")
    loaded = ctypes.CDLL(soname, mode=os.RTLD_NOLOAD)
    assert lib._handle == loaded._handle
    before = lib.openblas_get_num_threads()
    with single_blas_thread():
        assert loaded.openblas_get_num_threads() == 1
    assert loaded.openblas_get_num_threads() == before
