"""Fixed point: the generated C (compiled here) equals the integer model exactly, saturation
episodes included, and stays within the printed worst-case bound of the double reference."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest
from export_cases import make_loop

from pidsynth.errors import SpecError
from pidsynth.export import AntiWindup, simulate_controller, standard_excitation
from pidsynth.export.fixed_point import (
    QFormat,
    error_bound,
    fix_loop,
    parse_qformat,
    render_fixed_c,
    simulate_fixed,
)

CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")

CASES = ["pi_tustin", "pid_tustin", "pid_2dof_backward", "pid_zoh", "pid_matched", "pd_tustin", "p_only"]
FORMATS = ["Q15", "Q31", "Q7.24"]


@pytest.mark.parametrize("text, m, n", [("Q15", 0, 15), ("Q31", 0, 31), ("Q7.24", 7, 24), ("q3.12", 3, 12)])
def test_parse_qformat(text, m, n):
    assert parse_qformat(text) == QFormat(m, n)


@pytest.mark.parametrize(
    "text, match",
    [
        ("Q32", "1 \\+ m \\+ n <= 32"),
        ("Q16.16", "<= 32"),
        ("Q0.0", "n >= 1"),
        ("float", "expected a fixed-point format"),
    ],
)
def test_bad_qformat(text, match):
    with pytest.raises(SpecError, match=match):
        parse_qformat(text)


def test_quantize_saturates_and_rounds():
    q = QFormat(0, 15)
    assert q.quantize(0.5) == 16384 and q.quantize(2.0) == 32767 and q.quantize(-2.0) == -32768
    assert q.quantize(1.5 / 32768) == 2 and q.quantize(-1.5 / 32768) == -2


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("case_id", CASES)
def test_linear_regime_within_printed_bound(case_id, fmt):
    """Inputs scaled so no limit or saturation is active: |u_fixed - u_ref| <= bound, and the bound
    is the one printed in the generated header."""
    q = parse_qformat(fmt)
    loop = make_loop(case_id)
    scale = 0.04 * 2.0**q.m
    exc = standard_excitation(400, scale=scale, modes=False)
    ref = simulate_controller(loop, exc.r, exc.y)
    assert np.max(np.abs(ref)) < 0.9 * 2.0**q.m, "the test excitation must stay in the linear regime"
    fl = fix_loop(loop, q)
    got = simulate_fixed(fl, exc.r, exc.y) * q.lsb
    r_range, y_range = np.max(np.abs(exc.r)), np.max(np.abs(exc.y))
    rep = error_bound(fl, r_range, y_range, exc.n)
    err = np.max(np.abs(got - ref))
    assert err <= rep.bound
    assert err > 0.0  # quantization is visible: the comparison measures something
    header = render_fixed_c([loop], q, r_range=r_range, y_range=y_range, steps=exc.n).header
    assert f"<= {rep.bound:.3g} over {exc.n} samples" in header


def test_bound_grows_with_horizon_only_with_integral_action():
    q = parse_qformat("Q7.24")
    pi, pd = fix_loop(make_loop("pi_tustin"), q), fix_loop(make_loop("pd_tustin"), q)
    assert error_bound(pi, 1, 1, 2000).bound == pytest.approx(2 * error_bound(pi, 1, 1, 1000).bound, rel=1e-6)
    assert error_bound(pd, 1, 1, 2000).bound == error_bound(pd, 1, 1, 1000).bound


def test_fixed_loop_refuses_fast_tracking():
    loop = make_loop("pi_tustin", u_max=1.0, anti_windup=AntiWindup.BACK_CALCULATION, tracking_time=0.001)
    with pytest.raises(SpecError, match="tracking time >= dt"):
        fix_loop(loop, parse_qformat("Q15"))


# ------------------------------------------------------------------------------ compiled C
FEATURES = {
    "clamp": {"u_min": -0.3, "u_max": 0.35},
    "backcalc": {"u_min": -0.3, "u_max": 0.3, "anti_windup": "back_calculation", "tracking_time": 0.03},
    "none_rate": {"u_min": -0.4, "u_max": 0.4, "rate_limit": 8.0, "anti_windup": "none"},
    "linear": {},
}
C_LOOPS = [make_loop(cid, f"{cid}_{fid}", **feat) for cid in CASES for fid, feat in FEATURES.items()]


def _harness(loops) -> str:
    lines = [
        "#include <stdio.h>",
        '#include "pidsynth_controllers_fixed.h"',
        "int main(void)",
        "{",
        "    long r, y, um; int manual, reset;",
    ]
    lines += [f"    pidsynth_{lp.name}_q_state s{i};" for i, lp in enumerate(loops)]
    lines += [f"    pidsynth_{lp.name}_q_reset(&s{i});" for i, lp in enumerate(loops)]
    lines += ['    while (scanf("%ld %ld %d %ld %d", &r, &y, &manual, &um, &reset) == 5) {']
    for i, lp in enumerate(loops):
        lines += [
            f"        if (reset) pidsynth_{lp.name}_q_reset(&s{i});",
            (
                f'        printf("%ld ", (long)pidsynth_{lp.name}_q_step(&s{i}, (int32_t)r, (int32_t)y, manual, '
                "(int32_t)um));"
            ),
        ]
    lines += ['        printf("\\n");', "    }", "    return 0;", "}", ""]
    return "\n".join(lines)


@pytest.mark.skipif(CC is None, reason="no C compiler (cc, gcc or clang) on PATH")
@pytest.mark.parametrize("fmt", ["Q15", "Q31", "Q3.12"])
def test_compiled_fixed_point_equals_integer_model(tmp_path, fmt):
    q = parse_qformat(fmt)
    exc = standard_excitation(300, scale=0.5 * 2.0**q.m)  # saturates the limits and the Q range
    src = render_fixed_c(C_LOOPS, q)
    (tmp_path / src.header_name).write_text(src.header)
    (tmp_path / src.source_name).write_text(src.source)
    (tmp_path / "main.c").write_text(_harness(C_LOOPS))
    exe = tmp_path / "fixed"
    build = subprocess.run(
        [
            CC,
            "-std=c99",
            "-pedantic",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-O2",
            "-o",
            str(exe),
            str(tmp_path / "main.c"),
            str(tmp_path / src.source_name),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert build.returncode == 0, build.stderr
    rq = [q.quantize(v) for v in exc.r.tolist()]
    yq = [q.quantize(v) for v in exc.y.tolist()]
    uq = [q.quantize(v) for v in exc.u_manual.tolist()]
    stdin = "".join(
        f"{a} {b} {int(m)} {c} {int(z)}\n" for a, b, m, c, z in zip(rq, yq, exc.manual.tolist(), uq, exc.reset.tolist())
    )
    run = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True, check=True)
    got = np.array([[int(v) for v in line.split()] for line in run.stdout.splitlines()])
    for i, lp in enumerate(C_LOOPS):
        model = simulate_fixed(fix_loop(lp, q), exc.r, exc.y, manual=exc.manual, u_manual=exc.u_manual, reset=exc.reset)
        np.testing.assert_array_equal(got[:, i], model, err_msg=lp.name)
    limited = [i for i, lp in enumerate(C_LOOPS) if lp.name.endswith("_clamp")]
    assert any(np.any(got[:, i] == fix_loop(C_LOOPS[i], q).u_max) for i in limited), "limits must be hit"


def test_header_reports_every_loop():
    src = render_fixed_c(C_LOOPS[:3], "Q15")
    assert len(re.findall(r"\|u_fixed - u_float\| <= ", src.header)) == 3
    assert "malloc" not in src.source and "math.h" not in src.source
