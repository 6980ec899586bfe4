"""The NLP's trajectories: compiled step against the unrolled graph, derivatives against finite differences."""

from __future__ import annotations

import dataclasses
from collections import OrderedDict

import casadi as ca
import numpy as np
import pytest

from pidsynth.controller.gains import PIDGains
from pidsynth.errors import SolverError
from pidsynth.pipeline import problem_from_spec
from pidsynth.problem import SolverOptions
from pidsynth.spec import load_spec, packaged_spec_path, parse_spec
from pidsynth.synthesis.nlp import trajectories
from pidsynth.synthesis.nlp.solver import SynthesisNLP, make_scaling
from pidsynth.synthesis.nlp.trajectories import (
    build_trajectories,
    unrolled_trajectories,
)
from pidsynth.verification.simulate import simulate_scenarios

needs_compiler = pytest.mark.skipif(trajectories._compiler() is None, reason="no C compiler (cc, gcc or clang)")
MODES = ["never", pytest.param("always", marks=needs_compiler)]

FOPDT_PI = """
plant:
  fopdt: {K: 2, T: 1 s, L: 0.3 s}
sample_time: 50 ms
controller:
  loops: [{output: 0, structure: pi}]
scenarios:
  - {type: reference_step, size: 1}
  - {type: load_step, input: 0, size: 0.5}
"""

CONTINUOUS_PID = """
plant:
  expression: 1/(s*(0.1*s + 1))
controller:
  loops: [{output: 0, structure: pid, setpoint_weights: {b: 0.5}}]
scenarios:
  - {type: reference_step, size: 2}
"""


def _stage():
    return problem_from_spec(load_spec(packaged_spec_path()))


def _fopdt():
    return problem_from_spec(parse_spec(FOPDT_PI))


def _continuous():
    return problem_from_spec(parse_spec(CONTINUOUS_PID))


def _blocks():
    """Loops 0 and 1 coupled, loop 2 on its own: each step excites some states and gains only."""
    from pidsynth.plant.lti import Plant
    from pidsynth.problem import LoopConfig, Objective, Problem, Scenario

    B = np.array([[1.0, 0.3, 0.0], [0.2, 1.0, 0.0], [0.0, 0.0, 1.0]])
    plant = Plant(-np.diag([1.0, 1.5, 2.0]), B, np.eye(3), np.zeros((3, 3)), input_delay=(0.1, 0.05, 0.1))
    loops = (LoopConfig("a", 0, 0, "pi"), LoopConfig("b", 1, 1, "pid"), LoopConfig("c", 2, 2, "pi"))
    scenarios = (
        Scenario("step-a", "reference_step", 1.0, loop=0),
        Scenario("step-c", "reference_step", 2.0, loop=2),
        Scenario("load-b", "load_step", 0.5, input=1),
    )
    return Problem(
        plant=plant, loops=loops, scenarios=scenarios, requirements=(), objective=Objective(), horizon=3.0, dt=0.05
    )


# problem -> gains to take as the scaling reference (theta = 0); the tests evaluate at theta = 0.1, -0.05, ...
CASES = [
    pytest.param(
        _stage,
        [
            PIDGains(kp=0.03, ki=5.0, kd=9e-5, tf=3e-4, b=0.7, c=0.0),
            PIDGains(kp=0.03, ki=5.0, kd=9e-5, tf=3e-4, b=0.7, c=0.0),
            PIDGains(kp=0.2, ki=70.0, kd=1e-3, tf=5e-4, b=0.7, c=0.0),
        ],
        id="stage-3-pid",
    ),
    pytest.param(_fopdt, [PIDGains(kp=0.6, ki=0.5)], id="fopdt-pi-delay"),
    pytest.param(
        _blocks,
        [PIDGains(kp=0.8, ki=1.0), PIDGains(kp=1.0, ki=1.2, kd=0.05, tf=0.02), PIDGains(kp=0.7, ki=1.1)],
        id="block-coupled-sparse",
    ),
    pytest.param(_continuous, [PIDGains(kp=5.0, ki=2.0, kd=0.5, tf=0.05, b=0.5)], id="continuous-pid"),
]


def _theta(scaling):
    return np.array([0.1 * (-1) ** k / (1 + k) for k in range(scaling.size)])


def _values_and_jacobian(traj, theta0):
    theta = ca.MX.sym("theta", theta0.size)
    y = traj.function(theta)
    value, jac = ca.Function("f", [theta], [y, ca.jacobian(y, theta)])(theta0)
    return np.asarray(value).ravel(), np.asarray(jac)


@needs_compiler
@pytest.mark.parametrize(("make", "gains"), CASES)
def test_compiled_trajectories_equal_the_unrolled_graph(make, gains):
    problem = make()
    scaling = make_scaling(problem, gains)
    theta0 = _theta(scaling)
    compiled = build_trajectories(problem, scaling, "always")
    unrolled = unrolled_trajectories(problem, scaling)
    assert compiled.compiled and not unrolled.compiled
    assert compiled.layout == unrolled.layout and compiled.size == unrolled.size
    y_c, j_c = _values_and_jacobian(compiled, theta0)
    y_u, j_u = _values_and_jacobian(unrolled, theta0)
    assert np.max(np.abs(y_c - y_u)) <= 1e-10 * np.max(np.abs(y_u))
    assert np.max(np.abs(j_c - j_u)) <= 1e-10 * np.max(np.abs(j_u))


def _tower_top(base: int, samples: int) -> int:
    """The steps of the level CasADi's mapaccum builds above the last digit of ``samples`` in ``base``."""
    top = base
    while top <= samples:
        top *= base
    return top


@pytest.mark.parametrize("samples", [10_000, 12_000, 19_999, 20_000, 50_000, 99_999])
def test_a_long_horizons_tower_builds_about_the_horizon(samples):
    base = trajectories._horizon_base(samples)
    assert 8 <= base <= 64
    # CasADi's default base 10 builds up to ten times the horizon there (100,000 steps for 10,000 to 99,999)
    assert _tower_top(base, samples) <= min(1.15 * samples, _tower_top(10, samples))


@pytest.mark.parametrize("samples", [1, 7, 201, 1000, 5001, 9999])
def test_a_shorter_horizon_keeps_casadis_default_base(samples):
    assert trajectories._horizon_base(samples) == 10


@needs_compiler
def test_the_towers_base_leaves_the_trajectories_as_they_are(monkeypatch):
    """The same steps in the same order: bit for bit the trajectories and the Jacobian of base 10."""
    problem = _fopdt()
    scaling = make_scaling(problem, [PIDGains(kp=0.6, ki=0.5)])
    theta0 = _theta(scaling)
    # (the 401 samples of this loop in the base a 10,000-sample horizon would take: another tower than 10's)
    long_base = trajectories._horizon_base(10_000)
    assert long_base != 10
    monkeypatch.setattr(trajectories, "_horizon_base", lambda samples: long_base)
    chosen = build_trajectories(problem, scaling, "always")
    monkeypatch.setattr(trajectories, "_horizon_base", lambda samples: 10)
    default = build_trajectories(problem, scaling, "always")
    assert chosen.compiled and default.compiled
    y_c, j_c = _values_and_jacobian(chosen, theta0)
    y_d, j_d = _values_and_jacobian(default, theta0)
    np.testing.assert_array_equal(y_c, y_d)
    np.testing.assert_array_equal(j_c, j_d)


@pytest.mark.parametrize(("make", "gains"), CASES)
@pytest.mark.parametrize("mode", MODES)
def test_trajectory_jacobian_equals_central_differences(make, gains, mode):
    problem = make()
    scaling = make_scaling(problem, gains)
    theta0 = _theta(scaling)
    traj = build_trajectories(problem, scaling, mode)
    _, jac = _values_and_jacobian(traj, theta0)
    h = 1e-6
    columns = []
    for k in range(theta0.size):
        step = np.zeros(theta0.size)
        step[k] = h
        up = np.asarray(traj.function(theta0 + step)).ravel()
        down = np.asarray(traj.function(theta0 - step)).ravel()
        columns.append((up - down) / (2 * h))
    differences = np.column_stack(columns)
    assert np.max(np.abs(jac - differences)) <= 1e-6 * np.max(np.abs(jac))
    # a scalar of Y (as the objective is) is differentiated by one reverse sweep, not through the Jacobian
    weights = np.random.default_rng(7).standard_normal(traj.size)
    theta = ca.MX.sym("theta", theta0.size)
    gradient = ca.Function("g", [theta], [ca.gradient(ca.dot(ca.DM(weights), traj.function(theta)), theta)])
    want = jac.T @ weights  # the Jacobian just checked against differences, along another path
    assert np.max(np.abs(np.asarray(gradient(theta0)).ravel() - want)) <= 1e-9 * np.max(np.abs(want))


@pytest.mark.parametrize(("make", "gains"), CASES)
@pytest.mark.parametrize("mode", MODES)
def test_trajectories_equal_the_verifiers_simulation(make, gains, mode):
    """Y laid out per scenario as the layout says, against the verifier's own loop (one sample per step)."""
    problem = make()
    scaling = make_scaling(problem, gains)
    traj = build_trajectories(problem, scaling, mode)
    theta0 = _theta(scaling)
    y = np.asarray(traj.function(theta0)).ravel()
    # the gains at theta0 as the NLP sees them (a derivative filter set by its ratio N included)
    reference = simulate_scenarios(problem, scaling.gains_numeric(theta0, problem), oversample=1)
    for name, (offset, ny, nu) in traj.layout.items():
        block = y[offset : offset + (ny + nu) * traj.samples].reshape(traj.samples, ny + nu).T
        want_y, want_u = reference[name].y, reference[name].u
        assert np.max(np.abs(block[:ny] - want_y[:, : traj.samples])) <= 1e-9 * max(np.max(np.abs(want_y)), 1e-12)
        assert np.max(np.abs(block[ny:] - want_u[:, : traj.samples])) <= 1e-9 * max(np.max(np.abs(want_u)), 1e-12)


BLOCK_GAINS = [PIDGains(kp=0.8, ki=1.0), PIDGains(kp=1.0, ki=1.2, kd=0.05, tf=0.02), PIDGains(kp=0.7, ki=1.1)]


@needs_compiler
def test_auto_compiles_with_two_loops_or_more_only():
    one = _fopdt()
    single = build_trajectories(one, make_scaling(one, [PIDGains(kp=0.6, ki=0.5)]), "auto")
    assert not single.compiled and "one loop" in single.compile_note
    three = _blocks()
    assert build_trajectories(three, make_scaling(three, BLOCK_GAINS), "auto").compiled


def test_without_a_compiler_auto_uses_the_unrolled_graph_and_always_refuses(monkeypatch):
    monkeypatch.setattr(trajectories, "_compiler", lambda: None)
    problem = _blocks()
    scaling = make_scaling(problem, BLOCK_GAINS)
    traj = build_trajectories(problem, scaling, "auto")
    assert not traj.compiled and "no C compiler" in traj.compile_note
    with pytest.raises(SolverError, match=r"cannot compile the simulation: no C compiler .*solver.compile"):
        build_trajectories(problem, scaling, "always")


def _fake_compiler(monkeypatch, tmp_path, script: str):
    """A shell script as the C compiler, with nothing compiled earlier in the cache."""
    fake = tmp_path / "fake-cc"
    fake.write_text("#!/bin/sh\n" + script)
    fake.chmod(0o755)
    monkeypatch.setattr(trajectories, "_compiler", lambda: [str(fake)])
    monkeypatch.setattr(trajectories, "_compiled", OrderedDict())
    problem = _blocks()
    return problem, make_scaling(problem, BLOCK_GAINS)


def test_a_failing_compiler_falls_back_with_its_reason(monkeypatch, tmp_path):
    problem, scaling = _fake_compiler(monkeypatch, tmp_path, "echo 'fatal: no room' >&2\nexit 1\n")
    traj = build_trajectories(problem, scaling, "auto")
    assert not traj.compiled and "failed (fatal: no room)" in traj.compile_note
    y_u, _ = _values_and_jacobian(unrolled_trajectories(problem, scaling), np.zeros(scaling.size))
    y, _ = _values_and_jacobian(traj, np.zeros(scaling.size))
    assert np.array_equal(y, y_u)


def test_a_library_that_does_not_load_falls_back_and_always_says_why(monkeypatch, tmp_path):
    # "succeeds" and writes something that is no shared library
    problem, scaling = _fake_compiler(
        monkeypatch, tmp_path, 'while [ "$1" != "-o" ]; do shift; done\necho junk > "$2"\nexit 0\n'
    )
    traj = build_trajectories(problem, scaling, "auto")
    assert not traj.compiled and "cannot load the compiled library" in traj.compile_note
    with pytest.raises(SolverError, match=r"cannot compile the simulation: cannot load the compiled library"):
        build_trajectories(problem, scaling, "always")


@pytest.mark.parametrize(
    ("cc", "expected"),
    [
        ("no-such-compiler-xyz", "CC='no-such-compiler-xyz' is not a command on PATH"),
        ("   ", None),  # blank: as if unset
    ],
)
def test_cc_is_honoured_or_named(monkeypatch, cc, expected):
    monkeypatch.setenv("CC", cc)
    found = trajectories._compiler()
    if expected is None:
        assert found is None or isinstance(found, list)
    else:
        assert found == expected


@needs_compiler
def test_cc_with_arguments_compiles(monkeypatch):
    import shutil

    compiler = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    monkeypatch.setenv("CC", f"{compiler} -O0")
    monkeypatch.setattr(trajectories, "_compiled", OrderedDict())
    assert trajectories._compiler() == [compiler, "-O0"]
    problem = _blocks()
    assert build_trajectories(problem, make_scaling(problem, BLOCK_GAINS), "always").compiled


@pytest.mark.parametrize(
    ("mode", "error", "match"),
    [
        ("sometimes", SolverError, r"compile mode must be one of auto, never, always, found 'sometimes'"),
        ("", SolverError, r"found ''"),
    ],
)
def test_bad_compile_mode(mode, error, match):
    problem = _fopdt()
    with pytest.raises(error, match=match):
        build_trajectories(problem, make_scaling(problem, [PIDGains(kp=0.6, ki=0.5)]), mode)


def test_solver_options_refuse_a_bad_compile_mode():
    with pytest.raises(ValueError, match=r"compile mode must be 'auto', 'never' or 'always', found 'yes'"):
        SolverOptions(compile="yes")


@needs_compiler
def test_the_nlp_solves_alike_compiled_and_unrolled():
    """The same NLP either way: same rows at the start, and solutions that meet the same limits."""
    base = problem_from_spec(
        parse_spec(FOPDT_PI + "requirements:\n  - {type: overshoot, limit: 5 %}\n  - {type: ms, limit: 1.6}\n")
    )
    start = [PIDGains(kp=0.3, ki=0.2)]
    solutions, notes = [], []
    for mode in ("never", "always"):
        problem = dataclasses.replace(base, solver=dataclasses.replace(base.solver, compile=mode))
        nlp = SynthesisNLP(problem, start)
        notes.append(nlp.simulation_note)
        theta0 = nlp.scaling.theta(start)
        solutions.append((nlp, nlp._rows_at(theta0), nlp.solve(start)))
    assert notes == ["simulation not compiled: solver.compile is never", "simulation compiled"]
    (nlp_u, g_u, sol_u), (nlp_c, g_c, sol_c) = solutions
    assert np.max(np.abs(g_u - g_c)) <= 1e-10 * np.max(np.abs(g_u))
    for nlp, sol in ((nlp_u, sol_u), (nlp_c, sol_c)):
        assert sol.success and nlp.max_violation(sol.theta) <= 1e-6
    assert sol_c.objective == pytest.approx(sol_u.objective, rel=1e-4)


@pytest.mark.parametrize("mode", MODES)
def test_a_step_on_an_uncoupled_loop_moves_nothing_else(mode):
    problem = _blocks()
    scaling = make_scaling(
        problem, [PIDGains(kp=0.8, ki=1.0), PIDGains(kp=1.0, ki=1.2, kd=0.05, tf=0.02), PIDGains(kp=0.7, ki=1.1)]
    )
    traj = build_trajectories(problem, scaling, mode)
    y, jac = _values_and_jacobian(traj, _theta(scaling))
    offset, ny, nu = traj.layout["step-c"]
    rows = np.arange(offset, offset + (ny + nu) * traj.samples).reshape(traj.samples, ny + nu)
    others = rows[:, [0, 1, ny + 0, ny + 1]].ravel()  # outputs and inputs of loops a and b
    own = rows[:, [2, ny + 2]].ravel()
    gains_ab = [k for k, (loop, *_rest) in enumerate(scaling.entries) if loop in (0, 1)]
    gains_c = [k for k, (loop, *_rest) in enumerate(scaling.entries) if loop == 2]
    assert np.all(y[others] == 0.0) and np.all(jac[others] == 0.0)
    assert np.all(jac[np.ix_(own, gains_ab)] == 0.0)
    assert np.max(np.abs(y[own])) > 0.1 and np.max(np.abs(jac[np.ix_(own, gains_c)])) > 0.0


@needs_compiler
def test_the_compiled_jacobian_is_as_sparse_as_the_coupling():
    """Loops a, b and c's gains reach only their own block's signals: the Jacobian's structure says so."""
    problem = _blocks()
    scaling = make_scaling(problem, BLOCK_GAINS)
    traj = build_trajectories(problem, scaling, "always")
    theta = ca.MX.sym("theta", scaling.size)
    pattern = ca.Function("j", [theta], [ca.jacobian(traj.function(theta), theta)]).sparsity_out(0)
    structural = np.zeros(pattern.shape, dtype=bool)
    rows, cols = pattern.get_triplet()
    structural[rows, cols] = True
    gains_ab = [k for k, (loop, *_rest) in enumerate(scaling.entries) if loop in (0, 1)]
    gains_c = [k for k, (loop, *_rest) in enumerate(scaling.entries) if loop == 2]
    # a dense sensitivity would make every entry structural: here each scenario's rows leave out the gains
    # of the block its step does not reach (step-c: loops a and b; step-a and load-b: loop c)
    for name, unreached in (("step-c", gains_ab), ("step-a", gains_c), ("load-b", gains_c)):
        offset, ny, nu = traj.layout[name]
        block = structural[offset : offset + (ny + nu) * traj.samples]
        assert not block[:, unreached].any(), name
        assert block.any(), name


def _cache_case(monkeypatch, folder):
    monkeypatch.setenv("PIDSYNTH_CACHE_DIR", str(folder))
    monkeypatch.setattr(trajectories, "_compiled", OrderedDict())  # as in a new process
    problem = _blocks()
    return problem, make_scaling(problem, BLOCK_GAINS)


@needs_compiler
def test_a_compiled_library_is_kept_for_a_later_run(monkeypatch, tmp_path):
    problem, scaling = _cache_case(monkeypatch, tmp_path / "cache")
    first = build_trajectories(problem, scaling, "always")
    stored = list((tmp_path / "cache").glob("trajectories-*"))
    assert first.compiled and len(stored) == 1
    monkeypatch.setattr(trajectories, "_compiled", OrderedDict())  # a new process...

    def no_compiler(*args, **kwargs):
        raise AssertionError("the compiler ran")

    monkeypatch.setattr(trajectories.subprocess, "run", no_compiler)
    again = build_trajectories(problem, scaling, "always")  # ...loads the stored library, with no compiler run
    assert again.compiled
    theta0 = _theta(scaling)
    (y1, j1), (y2, j2) = _values_and_jacobian(first, theta0), _values_and_jacobian(again, theta0)
    assert np.array_equal(y1, y2) and np.array_equal(j1, j2)


@needs_compiler
def test_an_unloadable_stored_library_is_compiled_again_and_replaced(monkeypatch, tmp_path):
    problem, scaling = _cache_case(monkeypatch, tmp_path / "cache")
    build_trajectories(problem, scaling, "always")
    (stored,) = (tmp_path / "cache").glob("trajectories-*")
    stored.write_bytes(b"junk")
    monkeypatch.setattr(trajectories, "_compiled", OrderedDict())
    traj = build_trajectories(problem, scaling, "always")
    assert traj.compiled
    assert stored.stat().st_size > 4  # the library again, not the junk
    assert not list((tmp_path / "cache").glob(".*partial"))


@needs_compiler
def test_an_empty_cache_setting_keeps_no_library(monkeypatch, tmp_path):
    monkeypatch.setenv("PIDSYNTH_CACHE_DIR", "")
    assert trajectories.library_cache_dir() is None
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr(trajectories, "_compiled", OrderedDict())
    problem = _blocks()
    assert build_trajectories(problem, make_scaling(problem, BLOCK_GAINS), "always").compiled
    assert list(tmp_path.iterdir()) == []


def test_the_default_cache_folder_follows_the_platform(monkeypatch, tmp_path):
    monkeypatch.delenv("PIDSYNTH_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setenv("LOCALAPPDATA", str(tmp_path))
    folder = trajectories.library_cache_dir()
    if trajectories.sys.platform == "darwin":
        assert folder is not None and folder.parts[-3:] == ("Library", "Caches", "pidsynth")
    elif trajectories.sys.platform == "win32":
        assert folder == tmp_path / "pidsynth" / "Cache"
    else:
        assert folder == tmp_path / "pidsynth"


@needs_compiler
def test_a_cache_lookup_that_fails_does_not_stop_the_build(monkeypatch, tmp_path):
    problem, scaling = _cache_case(monkeypatch, tmp_path / "cache")

    def denied(folder):
        raise PermissionError(13, "Permission denied", str(folder))

    monkeypatch.setattr(trajectories, "_usable_folder", denied)
    assert build_trajectories(problem, scaling, "always").compiled


def test_no_home_directory_means_no_cache(monkeypatch):
    def homeless():
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.delenv("PIDSYNTH_CACHE_DIR", raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setattr(trajectories.Path, "home", staticmethod(homeless))
    if trajectories.sys.platform != "win32":
        assert trajectories.library_cache_dir() is None
    monkeypatch.setenv("PIDSYNTH_CACHE_DIR", "~nosuchuser-pidsynth/cache")
    assert trajectories.library_cache_dir() is None


@needs_compiler
@pytest.mark.skipif(not hasattr(trajectories.os, "getuid"), reason="POSIX permissions")
def test_a_folder_others_may_write_to_is_not_used(monkeypatch, tmp_path):
    """A stored library is code this process would run: a planted file in a shared folder is never loaded."""
    folder = tmp_path / "shared"
    folder.mkdir()
    folder.chmod(0o777)
    problem, scaling = _cache_case(monkeypatch, folder)
    build_trajectories(problem, scaling, "always")
    assert list(folder.iterdir()) == []  # nothing stored there
    # a file planted under the name the library is stored under is not loaded either
    folder.chmod(0o700)
    monkeypatch.setattr(trajectories, "_compiled", OrderedDict())
    build_trajectories(problem, scaling, "always")
    (stored,) = folder.glob("trajectories-*")
    stored.write_bytes(b"planted")
    folder.chmod(0o777)
    monkeypatch.setattr(trajectories, "_compiled", OrderedDict())
    assert build_trajectories(problem, scaling, "always").compiled
    assert stored.read_bytes() == b"planted"  # neither loaded nor replaced


@needs_compiler
def test_a_stored_library_is_used_when_its_time_cannot_be_touched(monkeypatch, tmp_path):
    """A read-only cache folder is still read (the recency update is best effort)."""
    problem, scaling = _cache_case(monkeypatch, tmp_path / "cache")
    build_trajectories(problem, scaling, "always")
    monkeypatch.setattr(trajectories, "_compiled", OrderedDict())

    def read_only(*args, **kwargs):
        raise PermissionError(30, "Read-only file system")

    def no_compiler(*args, **kwargs):
        raise AssertionError("the compiler ran")

    monkeypatch.setattr(trajectories.os, "utime", read_only)
    monkeypatch.setattr(trajectories.subprocess, "run", no_compiler)
    assert build_trajectories(problem, scaling, "always").compiled
