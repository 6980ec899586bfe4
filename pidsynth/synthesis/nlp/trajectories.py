"""The NLP's simulated responses and their gain sensitivities, from one compact step function.

The closed loop (ZOH plant and every loop's recurrence) is advanced one sample
by a small CasADi function of the state and the controller coefficients, and
repeated over the horizon with ``mapaccum``. Its forward sensitivities to the
gains come from a second step function that carries ``dz/dtheta`` beside the
state, with the coefficients' own gain derivatives as inputs, each with the
sparsity its scenario gives it. Both, and the reverse sweep of the first, are
C-compiled when a C compiler is at hand (about 1.5 s for the stage, once per
problem and reference gains: the gain scaling is compiled in), and the library
is kept between runs in a cache folder (:func:`library_cache_dir`).
Without one, the same step is unrolled into one SX graph and differentiated
by CasADi (the same numbers, about 3x slower for the stage; interpreted, the
compact step would be slower still).

The NLP builds its requirement rows on symbols of these trajectories and
gets their Jacobian as ``R_theta + R_Y dY/dtheta``; :class:`Trajectories`
holds that ``Y(theta)`` as one CasADi function that carries its own
derivatives.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from collections import OrderedDict
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from pidsynth.errors import SolverError
from pidsynth.problem import COMPILE_MODES, Problem
from pidsynth.synthesis.nlp.symbols import (
    controller_coefficients,
    controller_sample,
    sparse_dm,
    sx_function,
)

_COMPILE_TIMEOUT_S = 120.0
# -O1: on the stage it compiles in 0.6 s against 1.0 s at -O2, for a Jacobian about 7 % slower
_COMPILE_FLAGS = ("-O1",)
_CACHE_SIZE = 32
_STORED_LIBRARIES = 32  # compiled libraries kept in the cache folder between runs (newest first)
_STORE_FORMAT = 1  # part of a stored library's name: raise it when what is stored changes
# digest of the C source and compiler -> (the loaded functions, or None and why not), least recently used first
_compiled: OrderedDict[str, tuple[list[Any] | None, str]] = OrderedDict()

# the mapaccum tower's base from _TOWER_FROM samples on: each level unrolls at most _MAX_HORIZON_BASE calls
# of the one below, and at least _MIN_HORIZON_BASE, so that the calls between levels add at most 1/7 to the
# steps' own calls (below _TOWER_FROM: CasADi's default, 10)
_TOWER_FROM, _MIN_HORIZON_BASE, _MAX_HORIZON_BASE = 10_000, 8, 64
_CASADI_BASE = 10  # mapaccum's own default
_UNROLLED_SAMPLES = 5000  # one loop's simulation is unrolled (not compiled) up to this many samples


@dataclass(frozen=True)
class Trajectories:
    """``Y(theta)``: every scenario's outputs and inputs, stacked sample by sample.

    Attributes
    ----------
    function
        CasADi function ``theta -> Y`` (a column). Compiled, its Jacobian is the
        sensitivity function and its adjoint the compiled reverse sweep, so a
        CasADi graph that calls it differentiates through the compact step.
    layout
        Per scenario name: ``(offset, outputs, inputs)``; that scenario's block
        of ``Y`` is ``vec([y; u])`` of shape ``(outputs + inputs, samples)``.
    samples
        Horizon samples.
    compiled
        True if the step functions run as compiled C.
    compile_note
        Why they are not compiled (empty when they are).
    """

    function: Any
    layout: dict[str, tuple[int, int, int]]
    samples: int
    compiled: bool
    compile_note: str = ""

    @property
    def size(self) -> int:
        return sum((ny + nu) * self.samples for _, ny, nu in self.layout.values())


def _step_function(problem: Problem, coefficients: list[tuple[list, list, list]]) -> tuple[Any, int]:
    """The one-sample step ``(z, rd, p) -> (z_next, [y; u])`` over symbolic coefficients ``p``."""
    import casadi as ca

    flat = [c for loop in coefficients for part in loop for c in part]
    p = ca.SX.sym("p", len(flat))
    index = iter(range(len(flat)))
    loops = [tuple([p[next(index)] for _ in part] for part in loop) for loop in coefficients]
    plant = problem.plant.discretize(problem.step)
    A, B, C = (ca.DM(sparse_dm(np.asarray(M))) for M in (plant.A, plant.B, plant.C))
    n, m = plant.nstates, plant.ninputs
    orders = [len(a) - 1 for _, _, a in loops]
    nz, nl = n + sum(orders), len(problem.loops)
    z, rd = ca.SX.sym("z", nz), ca.SX.sym("rd", nl + m)
    r, d = rd[:nl], rd[nl:]
    x = z[:n]
    y = ca.mtimes(C, x)
    offsets = np.cumsum([n, *orders])
    w = [[z[int(offsets[i]) + j] for j in range(orders[i])] for i in range(nl)]
    u_loops, w_next = controller_sample(problem, loops, y, r, w)
    u = ca.vertcat(*[ca.SX(ui) if isinstance(ui, float) else ui for ui in u_loops])
    z_next = ca.vertcat(ca.mtimes(A, x) + ca.mtimes(B, u + d), *[wi for loop_w in w_next for wi in loop_w])
    out = ca.vertcat(y, u)
    return ca.Function("trajectory_step", [z, rd, p], [z_next, out]), nz


def _flat_coefficients(coefficients: list[tuple[list, list, list]]) -> Any:
    """Every loop's (br, by, a) coefficients as one SX column, in the order the step reads them."""
    import casadi as ca

    return ca.vertcat(
        *[ca.SX(c) if isinstance(c, (int, float)) else c for loop in coefficients for part in loop for c in part]
    )


def _step_inputs(problem: Problem, scenario: Any) -> np.ndarray:
    """A scenario's constant step inputs ``rd``: each loop's reference, then each plant input's load."""
    signals = problem.scenario_signals(scenario)
    return np.concatenate([np.asarray(signals.r, float).ravel(), np.asarray(signals.d, float).ravel()])


def _nonzero(expr: Any) -> np.ndarray:
    """Where ``expr`` is not identically zero (structurally, or as an SX zero constant)."""
    rows, cols = expr.sparsity().get_triplet()
    mask = np.zeros(expr.shape, dtype=bool)
    for r, c in zip(rows, cols):
        mask[r, c] = not expr[r, c].is_zero()
    return mask


def _pattern(mask: np.ndarray) -> Any:
    import casadi as ca

    rows, cols = np.nonzero(mask)
    return ca.Sparsity.triplet(mask.shape[0], mask.shape[1], rows.tolist(), cols.tolist())


def _scenario_functions(
    step: Any, nz: int, np_: int, dp_sparsity: Any, rd: np.ndarray, samples: int
) -> tuple[Any, Any]:
    """One scenario over the horizon: ``p -> [y; u]`` and ``(p, dp) -> (dY/dtheta)^T``.

    The state and its sensitivities are carried with the sparsity this
    scenario gives them: a state the step never excites stays exactly zero,
    and a gain reaches only the states its loop is coupled to (on a
    block-coupled plant most of ``dz/dtheta`` is zero).
    """
    import casadi as ca

    nth = dp_sparsity.size2()
    p = ca.SX.sym("p", np_)
    excited = np.zeros((nz, 1), dtype=bool)
    while True:  # the states this scenario reaches (a fixed point within nz steps)
        z = ca.SX.sym("z", _pattern(excited))
        z_next, out = step(z, ca.DM(rd), p)
        grown = excited | _nonzero(z_next)
        if np.array_equal(grown, excited):
            break
        excited = grown
    dp = ca.SX.sym("dp", dp_sparsity)
    jz, jp = ca.jacobian(z_next, z), ca.jacobian(z_next, p)
    reached = np.zeros((nz, nth), dtype=bool)
    while True:  # the states each gain reaches
        s = ca.SX.sym("s", _pattern(reached))
        s_next = ca.mtimes(jz, s) + ca.mtimes(jp, dp)
        grown = reached | _nonzero(s_next)
        if np.array_equal(grown, reached):
            break
        reached = grown
    # transposed, so the horizon's blocks side by side are the Jacobian's rows, sample after sample
    d_out = (ca.mtimes(ca.jacobian(out, z), s) + ca.mtimes(ca.jacobian(out, p), dp)).T
    primal = ca.Function("step", [z, p], [ca.project(z_next, z.sparsity()), ca.densify(out)])
    sensitivity = ca.Function(
        "sensitivity_step", [z, s, p, dp], [ca.project(z_next, z.sparsity()), ca.project(s_next, s.sparsity()), d_out]
    )
    pm, dpm = ca.MX.sym("p", np_), ca.MX.sym("dp", dp_sparsity)
    tower = {"base": _horizon_base(samples)}
    _, y = primal.mapaccum("horizon", samples, [0], [0], tower)(ca.DM(z.sparsity(), 0.0), pm)
    _, _, d_y = sensitivity.mapaccum("horizon_sensitivity", samples, [0, 1], [0, 1], tower)(
        ca.DM(z.sparsity(), 0.0), ca.DM(s.sparsity(), 0.0), pm, dpm
    )
    return ca.Function("responses", [pm], [y]), ca.Function("sensitivities", [pm, dpm], [d_y])


def _horizon_base(samples: int) -> int:
    """The ``base`` of CasADi's ``mapaccum`` tower for a horizon of ``samples`` steps.

    ``mapaccum`` writes ``samples`` in that base, one level of the tower per digit (each level repeats the
    one below ``base`` times), and builds one level beyond the last digit: its construction costs about
    4 µs per step of that top level, ``base ** digits`` steps. CasADi's default base 10 builds 100,000 steps
    for a horizon of 10,000 to 99,999 (0.3–0.4 s of the NLP's build at 20,000); from 10,000 samples on, the
    base from 8 to 64 whose top level is the smallest power above the horizon is taken (12 for 20,000:
    20,736 steps). Below that the default stays: a larger base puts more calls into the generated C (its
    digits' sum, and ``base`` calls per level), and the compile of a new problem took up to 0.5 s longer
    (1,000 to 8,000 samples) for a construction that costs at most 0.1 s there. The arithmetic of the
    steps, their order, and so the trajectories, are the same in any base.
    """
    if samples < _TOWER_FROM:
        return _CASADI_BASE
    best, best_top = _CASADI_BASE, math.inf
    for base in range(_MIN_HORIZON_BASE, _MAX_HORIZON_BASE + 1):
        top = base
        while top <= samples:
            top *= base
        if top < best_top:
            best, best_top = base, top
    return best


def _compiler() -> list[str] | str | None:
    """The compiler command (``$CC``, split like a shell, else gcc, cc or clang), or why there is none."""
    name = os.environ.get("CC", "").strip()
    if name:
        command = shlex.split(name)
        path = shutil.which(command[0]) if command else None
        return [path, *command[1:]] if path else f"CC={name!r} is not a command on PATH"
    for candidate in ("gcc", "cc", "clang"):
        path = shutil.which(candidate)
        if path:
            return [path]
    return None


def _error_line(stderr: str) -> str:
    """The first line of a compiler's output that names an error (else its last line)."""
    lines = [line.strip() for line in stderr.strip().splitlines() if line.strip()]
    errors = [line for line in lines if "error" in line.lower()]
    return (errors or lines or ["no message"])[0]


def _remember(digest: str, outcome: tuple[list[Any] | None, str]) -> None:
    _compiled[digest] = outcome
    while len(_compiled) > _CACHE_SIZE:
        _compiled.popitem(last=False)  # (a function still in use keeps its library loaded)


def library_cache_dir() -> Path | None:
    """Where compiled trajectory libraries are kept between runs; None: not kept.

    ``PIDSYNTH_CACHE_DIR`` chooses the folder (empty: keep none). By default it
    is ``$XDG_CACHE_HOME/pidsynth`` (else ``~/.cache/pidsynth``) on Linux,
    ``~/Library/Caches/pidsynth`` on macOS and ``%LOCALAPPDATA%\\pidsynth\\Cache``
    on Windows. A library is found again by the digest of its C source,
    compiler command, platform and C library, so a run of the same problem
    from the same reference gains skips the compile (about 1.5 s on the
    stage). The folder is the user's own: one that others may write to is
    not used (see :func:`_usable_folder`).
    """
    value = os.environ.get("PIDSYNTH_CACHE_DIR")
    try:
        if value is not None:
            return Path(value).expanduser() if value.strip() else None
        if sys.platform == "win32":
            base = os.environ.get("LOCALAPPDATA")
            return Path(base) / "pidsynth" / "Cache" if base else None
        if sys.platform == "darwin":
            return Path.home() / "Library" / "Caches" / "pidsynth"
        return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "pidsynth"
    except (RuntimeError, OSError):  # no home directory to be found (e.g. a container's unnamed user)
        return None


def _usable_folder(folder: Path) -> bool:
    """The folder is a directory of this user that nobody else may write to (POSIX; elsewhere: a directory).

    A library loaded from the cache runs as code in this process, so a
    folder another user could plant a file in is never used.
    """
    try:
        info = folder.stat()
    except OSError:
        return False
    if not folder.is_dir():
        return False
    if hasattr(os, "getuid"):
        return info.st_uid == os.getuid() and not info.st_mode & 0o022
    return True


def _stored_name(digest: str, suffix: str) -> str:
    # (a cache folder may be shared by machines of other architectures or C libraries)
    machine = f"{_STORE_FORMAT} {sys.platform} {platform.machine()} {' '.join(platform.libc_ver())}"
    key = hashlib.sha256(f"{digest} {machine}".encode()).hexdigest()
    return f"trajectories-{key[:40]}{suffix}"


def _stored_library(digest: str, suffix: str) -> Path | None:
    folder = library_cache_dir()
    if folder is None:
        return None
    path = folder / _stored_name(digest, suffix)
    try:
        if not (_usable_folder(folder) and path.is_file()):
            return None
    except OSError:
        return None
    with contextlib.suppress(OSError):  # (a read-only cache is still read)
        os.utime(path)  # the pruning keeps the most recently used
    return path


def _store_library(library: str, digest: str, suffix: str) -> None:
    """Keep a compiled library for later runs (best effort: a cache that cannot be written is skipped)."""
    folder = library_cache_dir()
    if folder is None:
        return
    target = folder / _stored_name(digest, suffix)
    partial = None
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        if not _usable_folder(folder):
            return
        handle, partial = tempfile.mkstemp(prefix=".partial-", dir=folder)  # (an unpredictable name)
        os.close(handle)
        shutil.copyfile(library, partial)
        os.replace(partial, target)  # (never half a library under the final name)
        partial = None
    except OSError:
        return
    finally:
        if partial is not None:
            with contextlib.suppress(OSError):
                os.unlink(partial)
    _prune(folder, suffix)


def _prune(folder: Path, suffix: str) -> None:
    """At most ``_STORED_LIBRARIES`` libraries, the most recently used; stray partial copies an hour old go."""

    def used(path: Path) -> float:
        try:
            return path.stat().st_mtime
        except OSError:
            return 0.0

    now = time.time()
    stale = [p for p in folder.glob(".partial-*") if now - used(p) > 3600]
    for old in [*sorted(folder.glob(f"trajectories-*{suffix}"), key=used, reverse=True)[_STORED_LIBRARIES:], *stale]:
        with contextlib.suppress(OSError):  # (e.g. a library another process has loaded, on Windows)
            old.unlink()


def _command(compiler: list[str], library: str, source: str) -> list[str]:
    return [*compiler, *_COMPILE_FLAGS, "-shared", "-fPIC", "-o", library, source, "-lm"]


def _compile(functions: list[Any]) -> tuple[list[Any] | None, str]:
    """The functions as one compiled C library, or None and the reason."""
    import casadi as ca

    compiler = _compiler()
    if compiler is None:
        return None, "no C compiler found (set CC, or install gcc)"
    if isinstance(compiler, str):
        return None, compiler
    work = tempfile.mkdtemp(prefix="pidsynth-")
    try:
        generator = ca.CodeGenerator("pidsynth_trajectories.c", {"with_header": False})
        for f in functions:
            generator.add(f)
        generator.generate(work + os.sep)
        source = os.path.join(work, "pidsynth_trajectories.c")
        with open(source, "rb") as fh:
            digest = hashlib.sha256(fh.read() + " ".join(_command(compiler, "LIBRARY", "SOURCE")).encode()).hexdigest()
        if digest in _compiled:
            _compiled.move_to_end(digest)
            return _compiled[digest]
        suffix = ".dll" if sys.platform == "win32" else ".so"
        stored = _stored_library(digest, suffix)
        if stored is not None:
            try:
                outcome: tuple[list[Any] | None, str] = ([ca.external(f.name(), str(stored)) for f in functions], "")
            except RuntimeError:
                pass  # unreadable or foreign: compiled again below, and replaced
            else:
                _remember(digest, outcome)
                return outcome
        library = os.path.join(work, "pidsynth_trajectories" + suffix)
        command = _command(compiler, library, source)
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=_COMPILE_TIMEOUT_S, check=False)
        except (OSError, subprocess.TimeoutExpired) as exc:
            outcome = (None, f"the C compiler {compiler[0]} failed to run ({exc})")
        else:
            if done.returncode != 0:
                outcome = (None, f"the C compiler {compiler[0]} failed ({_error_line(done.stderr)})")
            else:
                try:
                    outcome = ([ca.external(f.name(), library) for f in functions], "")
                except RuntimeError as exc:  # e.g. a temporary directory mounted noexec
                    first = (str(exc).strip().splitlines() or ["no message"])[0]
                    outcome = (
                        None,
                        (
                            f"cannot load the compiled library ({first}); point TMPDIR at a directory "
                            "that allows executables"
                        ),
                    )
                else:
                    _store_library(library, digest, suffix)
        # failures too: a broken compiler is not run again for the same code
        _remember(digest, outcome)
        return outcome
    finally:
        # a loaded library stays mapped after its file is gone (where the platform allows removing it)
        shutil.rmtree(work, ignore_errors=True)


def unrolled_trajectories(problem: Problem, scaling: Any) -> Trajectories:
    """``Y(theta)`` as the simulation unrolled into one SX graph (no compiler needed).

    The graph repeats the compiled path's step with the coefficients as
    expressions of ``theta``, and its Jacobian is the graph's own SX
    Jacobian: one forward sweep per gain, about 2.3 ms for the stage against
    0.75 ms compiled (``benchmarks/bench_compiled_sensitivities.py``), and no
    compile cost.
    """
    import casadi as ca

    theta = ca.SX.sym("theta", scaling.size)
    coeffs = controller_coefficients(problem, scaling.gains_symbolic(theta, problem))
    step, nz = _step_function(problem, coeffs)
    p = _flat_coefficients(coeffs)
    ny, m = problem.plant.noutputs, problem.plant.ninputs
    blocks, layout, offset = [], {}, 0
    for sc in problem.scenarios:
        rd = ca.DM(_step_inputs(problem, sc))
        z = ca.SX.zeros(nz, 1)
        for _k in range(problem.samples):
            z, out = step(z, rd, p)
            blocks.append(out)
        layout[sc.name] = (offset, ny, m)
        offset += (ny + m) * problem.samples
    function = sx_function("trajectories", theta, ca.vertcat(*blocks))
    return Trajectories(function, layout, problem.samples, compiled=False)


def build_trajectories(problem: Problem, scaling: Any, compile_mode: str = "auto") -> Trajectories:
    """``Y(theta)`` with its sensitivity Jacobian, compiled per ``compile_mode``.

    Parameters
    ----------
    problem
        The synthesis problem (plant, loops, scenarios, horizon).
    scaling
        The NLP's :class:`~pidsynth.synthesis.nlp.scaling.GainScaling`.
    compile_mode
        ``"auto"``: compile when the problem has two loops or more (or one sampled loop
        over more than 5000 samples) and a C compiler is found, else
        :func:`unrolled_trajectories`; ``"never"``:
        the unrolled graph;
        ``"always"``: compile or raise :class:`~pidsynth.errors.SolverError`.
    """
    import casadi as ca

    if compile_mode not in COMPILE_MODES:
        raise SolverError(f"the compile mode must be one of {', '.join(COMPILE_MODES)}, found {compile_mode!r}")
    if compile_mode == "never":
        return replace(unrolled_trajectories(problem, scaling), compile_note="solver.compile is never")
    if compile_mode == "auto" and len(problem.loops) < 2 and problem.samples <= _UNROLLED_SAMPLES:
        # one loop: the unrolled graph is as fast (its delay shifts cost nothing; 0.15 ms against 0.21 ms
        # for Jacobian and gradient of the delay-process example) and needs no compile (0.2-0.3 s); over a
        # long horizon its build costs more than a compile (20,000 samples: 1.6 s against 0.9 s)
        return replace(
            unrolled_trajectories(problem, scaling), compile_note="one loop, where the unrolled graph is as fast"
        )
    nth = scaling.size
    theta = ca.SX.sym("theta", nth)
    symbolic = controller_coefficients(problem, scaling.gains_symbolic(theta, problem))
    flat = _flat_coefficients(symbolic)
    coefficients = ca.Function("coefficients", [theta], [flat, ca.jacobian(flat, theta)])
    step, nz = _step_function(problem, symbolic)
    m, ny = problem.plant.ninputs, problem.plant.noutputs
    th = ca.MX.sym("theta", nth)
    p, dp = coefficients(th)
    blocks, jacobians, layout, offset = [], [], {}, 0
    for sc in problem.scenarios:
        responses, sensitivities = _scenario_functions(
            step, nz, flat.shape[0], dp.sparsity(), _step_inputs(problem, sc), problem.samples
        )
        blocks.append(ca.vec(responses(p)))
        jacobians.append(sensitivities(p, dp).T)
        layout[sc.name] = (offset, ny, m)
        offset += (ny + m) * problem.samples
    y = ca.vertcat(*blocks)
    out = ca.MX.sym("out", y.shape[0])
    # the whole map theta -> Y (and its Jacobian) is compiled, scenarios and coefficient derivatives included
    values = ca.Function("trajectories", [th], [y])
    # CasADi finds a compiled function's Jacobian and adjoint by these names: the constraint Jacobian uses
    # the sensitivities, the objective's gradient one reverse sweep (about a fifth of their cost)
    loaded, note = _compile(
        [values, ca.Function("jac_trajectories", [th, out], [ca.vertcat(*jacobians)]), values.reverse(1)]
    )
    if loaded is None:
        if compile_mode == "always":
            raise SolverError(f"cannot compile the simulation: {note}; set solver.compile to auto or never")
        # interpreted, the compact step was slower than the unrolled graph (5.6 ms against 2.2 ms per stage Jacobian)
        return replace(unrolled_trajectories(problem, scaling), compile_note=note)
    function = loaded[0]
    return Trajectories(function, layout, problem.samples, compiled=True)
