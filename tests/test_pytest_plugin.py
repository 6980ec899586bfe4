"""The pytest plugin, run on the examples with pytester: items, outcomes, messages, options, markers.

The expected passes and failures of the examples are the verdicts that
tests/test_testing.py cross-checks against python-control (e.g. the textbook chapter's
example 5.4.2 overshoots about 14.8 %, more than the 5 % it aimed at).
"""

from __future__ import annotations

import importlib.metadata
import shutil
from pathlib import Path

import pytest

pytest_plugins = ["pytester"]

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
# when pidsynth is installed with its entry point the plugin loads by itself; "-p" would register it twice
_INSTALLED = any(ep.value == "pidsynth.pytest_plugin" for ep in importlib.metadata.entry_points(group="pytest11"))
PLUGIN = [] if _INSTALLED else ["-p", "pidsynth.pytest_plugin"]

TEXTBOOK = [
    "textbook_5_4_1_root_locus_p.pidsynth.yaml",
    "textbook_5_4_2_root_locus_pi.pidsynth.yaml",
    "textbook_5_3_2_zn_ultimate_pid.pidsynth.yaml",
    "delay_process.pidsynth.yaml",
]


@pytest.fixture(scope="module", autouse=True)
def _modules_loaded_before_pytester():
    """Import what the inner runs import: pytester drops modules first imported inside a run."""
    import pidsynth.pytest_plugin  # noqa: F401 -- imported for its side effect before pytester runs
    from pidsynth.testing import check

    for name in ("textbook_5_4_1_root_locus_p.pidsynth.yaml", "delay_process.pidsynth.yaml"):
        check(EXAMPLES / name)


def _copy(pytester: pytest.Pytester, *names: str, into: str = ".") -> None:
    target = pytester.path / into
    target.mkdir(parents=True, exist_ok=True)
    for name in names:
        shutil.copy(EXAMPLES / name, target / name)


def _run(pytester: pytest.Pytester, *args: str) -> pytest.RunResult:
    # the plugin module is imported already (see above), so pytest cannot rewrite its asserts: fine;
    # the other plugins are blocked because each inner run would import them afresh (slow)
    quiet = ("no:cacheprovider", "no:unraisableexception", "no:hypothesispytest", "no:benchmark")
    return pytester.runpytest(
        *PLUGIN, *(a for p in quiet for a in ("-p", p)), "-W", "ignore::pytest.PytestAssertRewriteWarning", *args
    )


def test_textbook_examples_pass_and_fail_as_verified(pytester):
    _copy(pytester, *TEXTBOOK)
    result = _run(pytester, "-v", "--strict-markers")
    # 5.4.1: overshoot, settling, stability; 5.4.2: settling and stability pass, overshoot fails;
    # 5.3.2: four; delay process: six
    result.assert_outcomes(passed=3 + 2 + 4 + 6, failed=1)
    result.stdout.fnmatch_lines(
        [  # in collection order
            "delay_process.pidsynth.yaml::stability PASSED (margin 1 1/s)*",
            "delay_process.pidsynth.yaml::y::gain_margin PASSED (margin 3.7* dB)*",
            "textbook_5_4_1_root_locus_p.pidsynth.yaml::y::overshoot PASSED (margin 0.6* %)*",
            "textbook_5_4_2_root_locus_pi.pidsynth.yaml::y::overshoot FAILED*",
            "y: overshoot 15.* % > limit 5 % (scenario step)",
        ]
    )
    assert result.ret == pytest.ExitCode.TESTS_FAILED


def test_heavier_payload_fails_check_while_the_stored_stage_passes(pytester):
    _copy(pytester, "stage.pidsynth.yaml", "stage_heavy_payload.pidsynth.yaml")
    result = _run(pytester, "-v", "-rf")
    items = 28  # stability + 3 x (overshoot, settling, PM, GM, Ms, coupling) + 9 peak_control
    result.assert_outcomes(passed=2 * items - 2, failed=2)
    result.stdout.fnmatch_lines(
        [
            "stage.pidsynth.yaml::x::peak_control::step-y PASSED (margin 1.99* A)*",
            "stage_heavy_payload.pidsynth.yaml::x::overshoot FAILED*",
            "stage_heavy_payload.pidsynth.yaml::y::overshoot FAILED*",
            "x: overshoot 2*% > limit 5 % (scenario step-x)",
            "y: overshoot 2*% > limit 5 % (scenario step-y)",
            "FAILED stage_heavy_payload.pidsynth.yaml::x::overshoot*",
            "FAILED stage_heavy_payload.pidsynth.yaml::y::overshoot*",
        ]
    )


def test_the_robust_stage_checks_each_requirement_on_its_worst_model(pytester):
    # one item per requirement, verified on the three optimization models of the example; a heavier
    # payload on its heavy model (+60 % instead of +15 %) costs the coupled theta loop phase margin
    _copy(pytester, "stage_robust.pidsynth.yaml")
    wider = (EXAMPLES / "stage_robust.pidsynth.yaml").read_text().replace('mass: "+15 %"', 'mass: "+60 %"')
    assert 'mass: "+60 %"' in wider
    pytester.path.joinpath("stage_wider.pidsynth.yaml").write_text(wider)
    result = _run(pytester, "-v", "-rf")
    items = 28  # as for the single-model stage
    result.assert_outcomes(passed=2 * items - 1, failed=1)
    result.stdout.fnmatch_lines(
        [
            "stage_robust.pidsynth.yaml::theta::phase_margin PASSED (margin * deg)*",
            "stage_wider.pidsynth.yaml::theta::phase_margin FAILED*",
            "theta: phase_margin 34.* deg < limit 35 deg on model heavy-soft-weak",
        ]
    )


def test_only_the_glob_is_collected_and_it_is_configurable(pytester):
    _copy(pytester, "textbook_5_4_1_root_locus_p.pidsynth.yaml")
    shutil.copy(EXAMPLES / "textbook_5_4_2_root_locus_pi.pidsynth.yaml", pytester.path / "plain.yaml")
    default = _run(pytester, "--collect-only", "-q")
    default.stdout.fnmatch_lines(["textbook_5_4_1_root_locus_p.pidsynth.yaml::y::overshoot"])
    assert "plain.yaml" not in default.stdout.str()
    wide = _run(pytester, "--collect-only", "-q", "--pidsynth-specs", "plain*.yaml")
    wide.stdout.fnmatch_lines(["plain.yaml::y::overshoot", "plain.yaml::stability"])
    assert "textbook_5_4_1" not in wide.stdout.str()


def test_a_glob_with_a_directory_reaches_outside_testpaths(pytester):
    pytester.makeini("[pytest]\ntestpaths = tests\n")
    pytester.mkdir("tests")
    pytester.path.joinpath("tests", "test_unit.py").write_text("def test_one():\n    assert 1 + 1 == 2\n")
    _copy(pytester, "delay_process.pidsynth.yaml", into="examples")
    plain = _run(pytester, "-q")  # the project's own run: examples are not collected by accident
    plain.assert_outcomes(passed=1)
    reached = _run(pytester, "-q", "--pidsynth-specs", "examples/*.yaml")
    reached.assert_outcomes(passed=1 + 6)


def test_markers_select_and_strict_markers_accept_them(pytester):
    _copy(pytester, "textbook_5_4_1_root_locus_p.pidsynth.yaml")
    pytester.makepyfile(
        test_mine="""
        import pytest

        @pytest.mark.pidsynth_synthesize
        def test_marked():
            assert True
    """
    )
    selected = _run(pytester, "--strict-markers", "-m", "pidsynth")
    selected.assert_outcomes(passed=3, deselected=1)
    others = _run(pytester, "--strict-markers", "-m", "not pidsynth")
    others.assert_outcomes(passed=1, deselected=3)
    markers = _run(pytester, "--markers")
    markers.stdout.fnmatch_lines(["@pytest.mark.pidsynth:*", "@pytest.mark.pidsynth_synthesize:*"])


def test_a_spec_without_stored_gains_is_skipped_in_check_mode(pytester):
    pytester.path.joinpath("open.pidsynth.yaml").write_text(
        "plant: {transfer_function: {num: [5], den: [1, 1, 0]}}\nrequirements:\n  - {type: overshoot, limit: 5 %}\n"
    )
    result = _run(pytester, "-rs")
    result.assert_outcomes(skipped=2)
    result.stdout.fnmatch_lines(["*open.pidsynth.yaml stores no controller*--pidsynth-mode synthesize*"])


def test_a_broken_spec_is_a_collection_error_with_its_position(pytester):
    pytester.path.joinpath("bad.pidsynth.yaml").write_text(
        "plant: {transfer_function: {num: [5], den: [1, 1, 0]}}\nrequirements:\n  - {type: overshot, limit: 5 %}\n"
    )
    result = _run(pytester)
    assert result.ret == pytest.ExitCode.INTERRUPTED
    result.stdout.fnmatch_lines(["*bad.pidsynth.yaml:3:*requirements[[]0[]].type*overshot*"])


def test_synthesize_mode_runs_the_synthesis_once_per_spec(pytester, monkeypatch):
    import pidsynth.pytest_plugin
    from pidsynth.testing import check_design

    calls = []

    def fake_run_spec(spec, **_):
        # stands in for the optimizer: the stored design, verified
        calls.append(str(spec.source))
        return check_design(spec)

    monkeypatch.setattr(pidsynth.pytest_plugin, "run_spec", fake_run_spec)
    _copy(pytester, "textbook_5_4_1_root_locus_p.pidsynth.yaml")
    result = _run(pytester, "--pidsynth-mode", "synthesize", "-m", "pidsynth_synthesize", "--strict-markers")
    result.assert_outcomes(passed=3)
    assert len(calls) == 1
    unmarked = _run(pytester, "-m", "pidsynth_synthesize")  # check mode: items are not marked synthesize
    unmarked.assert_outcomes(deselected=3)
    assert len(calls) == 1


def test_fixture_and_assert_meets_in_a_hand_written_test(pytester):
    _copy(pytester, "delay_process.pidsynth.yaml", "textbook_5_4_2_root_locus_pi.pidsynth.yaml", into="specs")
    pytester.makepyfile(
        test_guard="""
        from pidsynth.testing import assert_meets

        def test_delay_process(pidsynth_result):
            first = pidsynth_result("specs/delay_process.pidsynth.yaml")
            assert_meets(first)
            assert pidsynth_result("specs/delay_process.pidsynth.yaml") is first

        def test_pi_design(pidsynth_result):
            assert_meets(pidsynth_result("specs/textbook_5_4_2_root_locus_pi.pidsynth.yaml"))
    """
    )
    result = _run(pytester, "test_guard.py")
    result.assert_outcomes(passed=1, failed=1)
    result.stdout.fnmatch_lines(
        [
            "*AssertionError: 1 of 3 hard requirements not met (textbook-5.4.2):",
            "*  y: overshoot 15.* % > limit 5 % (scenario step)",
        ]
    )


def test_bad_mode_is_a_usage_error(pytester):
    result = _run(pytester, "--pidsynth-mode", "optimize")
    assert result.ret == pytest.ExitCode.USAGE_ERROR
    result.stderr.fnmatch_lines(["*invalid choice: 'optimize'*"])
