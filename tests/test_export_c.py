"""C export: compiled with the machine's C compiler, run on the standard excitation, compared
with the Python reference (1e-12 relative in double; float rounding in float)."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from export_cases import all_loops

from pidsynth.errors import SpecError
from pidsynth.export import simulate_controller, standard_excitation
from pidsynth.export.c import render_c

CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc or clang) on PATH")

LOOPS = all_loops()
EXC = standard_excitation(300)


def _harness(loops, real: str) -> str:
    """A main() that reads one sample per line (r y manual u_manual reset) and prints every loop's u."""
    fmt = "%lf" if real == "double" else "%f"
    lines = [
        "#include <stdio.h>",
        '#include "pidsynth_controllers.h"',
        "int main(void)",
        "{",
        f"    {real} r, y, um; int manual, reset;",
    ]
    lines += [f"    pidsynth_{lp.name}_state s{i};" for i, lp in enumerate(loops)]
    lines += [f"    pidsynth_{lp.name}_reset(&s{i});" for i, lp in enumerate(loops)]
    lines += [f'    while (scanf("{fmt} {fmt} %d {fmt} %d", &r, &y, &manual, &um, &reset) == 5) {{']
    for i, lp in enumerate(loops):
        lines += [
            f"        if (reset) pidsynth_{lp.name}_reset(&s{i});",
            f'        printf("%.17g ", (double)pidsynth_{lp.name}_step(&s{i}, r, y, manual, um));',
        ]
    lines += ['        printf("\\n");', "    }", "    return 0;", "}", ""]
    return "\n".join(lines)


def _run_c(tmp_path, loops, precision: str, exc=EXC) -> np.ndarray:
    src = render_c(loops, precision=precision)
    (tmp_path / src.header_name).write_text(src.header)
    (tmp_path / src.source_name).write_text(src.source)
    (tmp_path / "main.c").write_text(_harness(loops, precision))
    exe = tmp_path / "ctrl"
    cmd = [
        CC,
        "-std=c99",
        "-pedantic",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-O2",
        "-ffp-contract=off",
        "-o",
        str(exe),
        str(tmp_path / "main.c"),
        str(tmp_path / src.source_name),
    ]
    build = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert build.returncode == 0, build.stderr
    rows = zip(exc.r.tolist(), exc.y.tolist(), exc.manual.tolist(), exc.u_manual.tolist(), exc.reset.tolist())
    stdin = "".join(f"{r!r} {y!r} {int(m)} {um!r} {int(z)}\n" for r, y, m, um, z in rows)
    run = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True, check=True)
    return np.array([[float(v) for v in line.split()] for line in run.stdout.splitlines()])


def _references(loops, exc=EXC) -> np.ndarray:
    return np.column_stack(
        [
            simulate_controller(lp, exc.r, exc.y, manual=exc.manual, u_manual=exc.u_manual, reset=exc.reset)
            for lp in loops
        ]
    )


@pytest.fixture(scope="module")
def double_run(tmp_path_factory):
    loops = [lp for _, lp in LOOPS]
    return _run_c(tmp_path_factory.mktemp("c_double"), loops, "double"), _references(loops)


@pytest.mark.parametrize("index", range(len(LOOPS)), ids=[c for c, _ in LOOPS])
def test_double_matches_reference(double_run, index):
    got, ref = double_run
    assert got.shape == ref.shape
    scale = max(np.max(np.abs(ref[:, index])), 1e-300)
    np.testing.assert_allclose(got[:, index], ref[:, index], rtol=1e-12, atol=1e-12 * scale)


def test_float_matches_reference_to_float_rounding(tmp_path):
    loops = [lp for cid, lp in LOOPS if cid.endswith(("clamp", "backcalc", "none_rate"))]
    got = _run_c(tmp_path, loops, "float")
    ref = _references(loops)
    scale = np.max(np.abs(ref), axis=0)
    # single precision: 2^-24 relative per operation, amplified by the integrator over 300 samples
    assert np.all(np.max(np.abs(got - ref), axis=0) <= 2e-4 * scale)
    # and it is not the double result: the comparison above has something to measure
    assert np.any(got != ref)


def test_header_has_no_dynamic_memory_or_libm():
    src = render_c([lp for _, lp in LOOPS])
    text = src.header + src.source
    for banned in ("malloc", "free(", "math.h", "fmin", "fmax"):
        assert banned not in text


def test_bad_precision():
    with pytest.raises(SpecError, match="'double' or 'float'"):
        render_c([LOOPS[0][1]], precision="half")
