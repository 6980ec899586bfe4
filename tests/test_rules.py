"""The classical tuning-rule table (pidsynth.synthesis.classical.rules).

Expected settings are written here independently, as the literature states them:

* Ziegler & Nichols (1942), step response: P Kp = T/(KL); PI 0.9T/(KL), Ti = L/0.3;
  PID 1.2T/(KL), Ti = 2L, Td = L/2. Ultimate gain: P 0.5Ku; PI 0.45Ku, Ti = Tu/1.2;
  PID 0.6Ku, Ti = Tu/2, Td = Tu/8. The thesis and textbook chapters' variants, corrected.
* Chien, Hrones & Reswick (1952): the corrected table.
* Cohen & Coon (1953): the thesis chapter's Table 4-5, corrected.
* Åström & Hägglund (2004) AMIGO; Skogestad (2003) SIMC; IMC (Rivera et al. 1986,
  settings of Chien & Fruehauf 1990); Tyreus & Luyben (1992).
* The textbook chapter worked examples 5.3.1 (Kp = 3.0, Ti = 0.4, Td = 0.1, not the misprinted
  1.2) and 5.3.2 (Kp = 9, Ti = 0.4443, Td = 0.1111).
* Ultimate points of FOPDT models from ``atan(wT) + wL = pi`` (brentq, here).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable

import numpy as np
import pytest
from scipy.optimize import brentq

from pidsynth.controller.gains import Structure
from pidsynth.errors import NotApplicableError, PlantError
from pidsynth.plant.fopdt import FOPDT
from pidsynth.plant.lti import Plant
from pidsynth.synthesis.classical.rules import (
    RULES,
    applicable_rules,
    get_rule,
    rule_ids,
    tune,
    tune_fopdt,
)

LAG = FOPDT(1.7, 2.3, 0.6)  # tau = 0.21: lag-dominant
DELAY = FOPDT(0.8, 0.9, 1.5)  # tau = 0.63: delay-dominant
REVERSE = FOPDT(-2.5, 1.2, 0.4)  # negative gain
MODELS = [LAG, DELAY, REVERSE]

Settings = tuple[float, float | None, float | None]
Expect = Callable[[float, float, float], Settings]


def amigo_pi(K: float, T: float, L: float) -> Settings:
    return (
        0.15 / K + (0.35 - L * T / (L + T) ** 2) * T / (K * L),
        0.35 * L + 13 * L * T**2 / (T**2 + 12 * L * T + 7 * L**2),
        None,
    )


def amigo_pid(K: float, T: float, L: float) -> Settings:
    return ((0.2 + 0.45 * T / L) / K, (0.4 * L + 0.8 * T) / (L + 0.1 * T) * L, 0.5 * L * T / (0.3 * L + T))


def cohen_coon(k0: float, k1: float, ti=None, td=None) -> Expect:
    def expect(K: float, T: float, L: float) -> Settings:
        a, tau = K * L / T, L / (L + T)
        kp = k0 / a * (1 + k1 * tau / (1 - tau))
        return kp, None if ti is None else ti(tau) * L, None if td is None else td(tau) * L

    return expect


FOPDT_EXPECTED: dict[tuple[str, str], Expect] = {
    ("zn-step", "p"): lambda K, T, L: (T / (K * L), None, None),
    ("zn-step", "pi"): lambda K, T, L: (0.9 * T / (K * L), L / 0.3, None),
    ("zn-step", "pid"): lambda K, T, L: (1.2 * T / (K * L), 2 * L, L / 2),
    ("chr-setpoint-0", "p"): lambda K, T, L: (0.3 * T / (K * L), None, None),
    ("chr-setpoint-0", "pi"): lambda K, T, L: (0.35 * T / (K * L), 1.2 * T, None),
    ("chr-setpoint-0", "pid"): lambda K, T, L: (0.6 * T / (K * L), T, 0.5 * L),
    ("chr-setpoint-20", "p"): lambda K, T, L: (0.7 * T / (K * L), None, None),
    ("chr-setpoint-20", "pi"): lambda K, T, L: (0.6 * T / (K * L), T, None),
    ("chr-setpoint-20", "pid"): lambda K, T, L: (0.95 * T / (K * L), 1.4 * T, 0.47 * L),
    ("chr-load-0", "p"): lambda K, T, L: (0.3 * T / (K * L), None, None),
    ("chr-load-0", "pi"): lambda K, T, L: (0.6 * T / (K * L), 4 * L, None),
    ("chr-load-0", "pid"): lambda K, T, L: (0.95 * T / (K * L), 2.4 * L, 0.42 * L),
    ("chr-load-20", "p"): lambda K, T, L: (0.7 * T / (K * L), None, None),
    ("chr-load-20", "pi"): lambda K, T, L: (0.7 * T / (K * L), 2.3 * L, None),
    ("chr-load-20", "pid"): lambda K, T, L: (1.2 * T / (K * L), 2 * L, 0.42 * L),
    ("cohen-coon", "p"): cohen_coon(1.0, 0.35),
    ("cohen-coon", "pi"): cohen_coon(0.9, 0.92, ti=lambda t: (3.3 - 3 * t) / (1 + 1.2 * t)),
    ("cohen-coon", "pd"): cohen_coon(1.24, 0.13, td=lambda t: (0.27 - 0.36 * t) / (1 - 0.87 * t)),
    ("cohen-coon", "pid"): cohen_coon(
        1.35, 0.18, ti=lambda t: (2.5 - 2 * t) / (1 - 0.39 * t), td=lambda t: (0.37 - 0.37 * t) / (1 - 0.81 * t)
    ),
    ("amigo", "pi"): amigo_pi,
    ("amigo", "pid"): amigo_pid,
    # SIMC with the recommended tau_c = L.
    ("simc", "pi"): lambda K, T, L: (T / (K * 2 * L), min(T, 8 * L), None),
    # IMC with the default lambda = max(0.8 L, 0.1 T).
    ("imc", "pi"): lambda K, T, L: (T / (K * (max(0.8 * L, 0.1 * T) + L)), T, None),
    ("imc", "pid"): lambda K, T, L: (
        (2 * T + L) / (K * (2 * max(0.8 * L, 0.1 * T) + L)),
        T + L / 2,
        T * L / (2 * T + L),
    ),
}


def ultimate_of(model: FOPDT) -> tuple[float, float]:
    K, T, L = model.K, model.T, model.L
    w = brentq(lambda x: math.atan(x * T) + x * L - math.pi, 1e-9, math.pi / L, xtol=1e-15)
    return math.copysign(math.hypot(1.0, w * T) / abs(K), K), 2 * math.pi / w


ULTIMATE_EXPECTED: dict[tuple[str, str], Callable[[float, float], Settings]] = {
    ("zn-ultimate", "p"): lambda ku, tu: (0.5 * ku, None, None),
    ("zn-ultimate", "pi"): lambda ku, tu: (0.45 * ku, tu / 1.2, None),
    ("zn-ultimate", "pid"): lambda ku, tu: (0.6 * ku, tu / 2, tu / 8),
    ("tyreus-luyben", "pi"): lambda ku, tu: (ku / 3.2, 2.2 * tu, None),
    ("tyreus-luyben", "pid"): lambda ku, tu: (ku / 2.2, 2.2 * tu, tu / 6.3),
}


def assert_settings(result, expected: Settings, rel: float = 1e-9) -> None:
    kp, ti, td = expected
    assert result.kp == pytest.approx(kp, rel=rel)
    if ti is None:
        assert result.ti is None
    else:
        assert result.ti == pytest.approx(ti, rel=rel)
    if td is None:
        assert result.td is None
    else:
        assert result.td == pytest.approx(td, rel=rel)


@pytest.mark.parametrize("model", MODELS, ids=["lag", "delay", "reverse"])
@pytest.mark.parametrize(("rule", "structure"), list(FOPDT_EXPECTED))
def test_fopdt_rules_match_the_literature(rule: str, structure: str, model: FOPDT) -> None:
    result = tune_fopdt(model, rule, structure=structure)
    assert_settings(result, FOPDT_EXPECTED[rule, structure](model.K, model.T, model.L))
    assert result.structure is Structure(structure)
    assert result.model == {"K": model.K, "T": model.T, "L": model.L, "method": model.method} | (
        {"tau_c": result.model["tau_c"]} if rule in ("simc", "imc") else {}
    )


@pytest.mark.parametrize("model", MODELS, ids=["lag", "delay", "reverse"])
@pytest.mark.parametrize(("rule", "structure"), list(ULTIMATE_EXPECTED))
def test_ultimate_rules_match_the_literature(rule: str, structure: str, model: FOPDT) -> None:
    ku, tu = ultimate_of(model)
    result = tune_fopdt(model, rule, structure=structure)
    assert_settings(result, ULTIMATE_EXPECTED[rule, structure](ku, tu), rel=1e-8)
    assert result.model["ku"] == pytest.approx(ku, rel=1e-9)
    assert result.model["tu"] == pytest.approx(tu, rel=1e-9)


def test_every_rule_and_structure_is_covered_by_the_tables() -> None:
    covered = set(FOPDT_EXPECTED) | set(ULTIMATE_EXPECTED)
    table = {(r.id, s.value) for r in (v[0] for v in RULES.values()) if r.needs != "plant" for s in r.structures}
    assert table == covered


def test_textbook_531_zn_step_pid() -> None:
    result = tune(Plant.from_tf([2.0], [1.0, 1.0], 0.2), "zn-step")
    assert (result.kp, result.ti, result.td) == pytest.approx((3.0, 0.4, 0.1), rel=1e-12)
    assert result.gains.tf == pytest.approx(0.01, rel=1e-12)  # Td/N with N = 10
    assert result.ki == pytest.approx(7.5) and result.kd == pytest.approx(0.3)
    assert result.model["method"] == "exact"
    assert result.warnings == ()


def test_textbook_532_zn_ultimate_pid() -> None:
    plant = Plant.from_tf([1.0], np.polymul([0.1, 1.0], [0.2, 1.0, 0.0]))
    result = tune(plant, "zn-ultimate")
    assert result.kp == pytest.approx(9.0, rel=1e-12)
    assert result.ti == pytest.approx(0.4443, abs=5e-5)
    assert result.td == pytest.approx(0.1111, abs=5e-5)
    assert result.model["ku"] == pytest.approx(15.0)


@pytest.mark.parametrize(
    ("rule", "variant", "structure", "expected"),
    [
        ("zn-step", "thesis", "pi", lambda m, u: (0.9 / m.a, 3.0 * m.L, None)),
        ("zn-step", "textbook", "pi", lambda m, u: (0.9 / m.a, 3.3 * m.L, None)),
        ("zn-ultimate", "textbook", "pi", lambda m, u: (0.45 * u[0], 0.83 * u[1], None)),
        ("zn-ultimate", "thesis", "pi", lambda m, u: (0.4 * u[0], 0.8 * u[1], None)),
        ("zn-ultimate", "thesis", "pid", lambda m, u: (0.6 * u[0], 0.5 * u[1], 0.12 * u[1])),
        ("chr-setpoint-0", "thesis-printed", "pid", lambda m, u: (0.6 / m.a, m.T, 0.42 * m.L)),
        ("chr-setpoint-20", "thesis-printed", "pid", lambda m, u: (0.95 / m.a, 1.4 * m.T, 0.47 * m.T)),
        ("chr-load-0", "thesis-printed", "pi", lambda m, u: (0.6 / m.a, 4 * m.T, None)),
        ("chr-load-20", "thesis-printed", "pid", lambda m, u: (1.2 / m.a, 2 * m.T, 0.42 * m.T)),
    ],
)
def test_variants(rule: str, variant: str, structure: str, expected) -> None:
    result = tune_fopdt(LAG, rule, structure=structure, variant=variant)
    assert result.variant == variant
    assert_settings(result, expected(LAG, ultimate_of(LAG)), rel=1e-8)
    default = tune_fopdt(LAG, rule, structure=structure)
    assert (default.ti, default.td) != (result.ti, result.td)


def test_variants_agree_where_the_tables_agree() -> None:
    for rule in ("zn-step", "zn-ultimate"):
        for variant in (r.variant for r in RULES[rule]):
            assert tune_fopdt(LAG, rule, structure="p", variant=variant).kp == tune_fopdt(LAG, rule, structure="p").kp
    assert tune_fopdt(LAG, "zn-ultimate", variant="textbook").gains == tune_fopdt(LAG, "zn-ultimate").gains


@pytest.mark.parametrize(
    ("model", "structure", "b", "c"),
    [(LAG, "pi", 0.0, 1.0), (LAG, "pid", 0.0, 0.0), (DELAY, "pi", 1.0, 1.0), (DELAY, "pid", 1.0, 0.0)],
)
def test_amigo_setpoint_weights(model: FOPDT, structure: str, b: float, c: float) -> None:
    result = tune_fopdt(model, "amigo", structure=structure)
    assert (result.gains.b, result.gains.c) == (b, c)
    plain = tune_fopdt(model, "amigo", structure=structure, setpoint_weighting=False)
    assert (plain.gains.b, plain.gains.c) == (1.0, 1.0)
    assert plain.kp == result.kp


@pytest.mark.parametrize("tau_c", [0.1, 0.6, 5.0])
def test_simc_and_imc_closed_loop_time_constant(tau_c: float) -> None:
    K, T, L = LAG.K, LAG.T, LAG.L
    simc = tune_fopdt(LAG, "simc", structure="pi", tau_c=tau_c)
    assert (simc.kp, simc.ti) == pytest.approx((T / (K * (tau_c + L)), min(T, 4 * (tau_c + L))), rel=1e-12)
    imc = tune_fopdt(LAG, "imc", tau_c=tau_c)
    assert (imc.kp, imc.ti, imc.td) == pytest.approx(
        ((2 * T + L) / (K * (2 * tau_c + L)), T + L / 2, T * L / (2 * T + L)), rel=1e-12
    )
    assert simc.model["tau_c"] == imc.model["tau_c"] == tau_c


def test_simc_without_dead_time_needs_tau_c() -> None:
    model = FOPDT(2.0, 3.0, 0.0)
    with pytest.raises(NotApplicableError, match="pass tau_c"):
        tune_fopdt(model, "simc", structure="pi")
    result = tune_fopdt(model, "simc", structure="pi", tau_c=0.5)
    assert (result.kp, result.ti) == pytest.approx((3.0 / (2.0 * 0.5), 2.0), rel=1e-12)


def test_filter_ratio() -> None:
    assert tune_fopdt(LAG, "zn-step", filter_ratio=5.0).gains.tf == pytest.approx(0.3 / 5.0)
    assert tune_fopdt(LAG, "zn-step", filter_ratio=None).gains.tf == 0.0
    assert tune_fopdt(LAG, "zn-step", structure="pi").gains.tf == 0.0


def test_tune_on_a_plant_identifies_the_model() -> None:
    plant = Plant.from_tf([1.0], [1.0, 2.0, 1.0])
    result = tune(plant, "zn-step", structure="pi")
    # Tangent at the inflection point of 1/(s+1)^2: L = 3 - e, T = e.
    L, T = 3 - math.e, math.e
    assert result.model["method"] == "tangent"
    assert_settings(result, (0.9 * T / L, L / 0.3, None), rel=1e-6)
    two_point = tune(plant, "zn-step", structure="pi", identification="two-point")
    assert two_point.model["method"] == "two-point"
    assert two_point.kp != result.kp


def test_tune_and_tune_fopdt_agree_on_an_exact_fopdt_plant() -> None:
    for rule in ("zn-step", "amigo", "imc", "zn-ultimate", "tyreus-luyben"):
        a, b = tune(LAG.plant(), rule).gains, tune_fopdt(LAG, rule).gains
        assert (a.kp, a.ki, a.kd, a.tf, a.b, a.c) == pytest.approx((b.kp, b.ki, b.kd, b.tf, b.b, b.c), rel=1e-9)


def test_plant_rules_through_tune() -> None:
    plant = Plant.from_tf([4.0], np.polymul(np.polymul([0.1, 1.0], [0.2, 1.0]), [0.5, 1.0]))
    result = tune(plant, "zn-frequency", phase_margin=45.0)
    assert result.kp == pytest.approx(10 * math.sqrt(2) * 0.7 / 4, rel=1e-9)
    assert result.model["phase_margin"] == pytest.approx(45.0)
    motor = tune(Plant.from_tf([5.0], [1.0, 1.0, 0.0]), "rootlocus", structure="p", zeta=0.707)
    assert motor.kp == pytest.approx(0.1, rel=1e-3)
    assert motor.ki == 0.0
    speed = tune(Plant.from_tf([5.0], [1.0, 1.0]), "rootlocus", structure="pi", overshoot=5, settling_time=1, band=5)
    assert speed.kp == pytest.approx(1.0, rel=1e-9)
    assert any("approximate" in w for w in speed.warnings)
    json.dumps(speed.as_dict())
    json.dumps(result.as_dict())


def test_lightly_damped_plant_gets_a_caveat() -> None:
    # zeta = 0.5/(2 sqrt(0.3*100)) = 0.046: the FOPDT model of this axis is crude.
    result = tune(Plant.from_tf([1.0], [0.3, 0.5, 100.0]), "zn-step", structure="pi")
    assert any("lightly damped poles (damping ratio 0.0456)" in w for w in result.warnings)
    assert not any("lightly damped" in w for w in tune(Plant.from_tf([1.0], [1.0, 1.0, 1.0]), "zn-step").warnings)


def test_zn_step_range_warning() -> None:
    result = tune(Plant.from_tf([1.0], [1.0, 1.0], 0.05), "zn-step")
    assert result.warnings[0].startswith("L/T = 0.05 outside the zn-step range 0.15..0.6")
    assert tune(Plant.from_tf([1.0], [1.0, 1.0], 0.3), "zn-step").warnings == ()


PLANT = Plant.from_tf([2.0], [1.0, 1.0], 0.2)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: tune(PLANT, "zn-stp"), NotApplicableError, "unknown tuning rule 'zn-stp'. Did you mean 'zn-step'"),
        (lambda: tune(PLANT, "amigo", structure="pd"), NotApplicableError, "structures it supports are pi, pid"),
        (
            lambda: tune(PLANT, "simc", structure="pi", tauc=1.0),
            NotApplicableError,
            "no option 'tauc'. Did you mean 'tau_c'",
        ),
        (lambda: tune(PLANT, "zn-step", variant="zn1934"), NotApplicableError, "variants are zn1942, textbook, thesis"),
        (lambda: tune(PLANT, "zn-step", structure="pidd"), NotApplicableError, "unknown controller structure"),
        (lambda: tune(Plant.from_tf([1.0], [1.0, 1.0, 0.0]), "zn-step"), NotApplicableError, "integrates"),
        (
            lambda: tune(Plant.from_tf([1.0], [0.3, 0.5, 100.0]), "zn-ultimate"),
            NotApplicableError,
            "ultimate gain is infinite",
        ),
        (
            lambda: tune(Plant.from_tf([1.0], [1.0, 1.0]), "zn-step"),
            NotApplicableError,
            "L = 0 outside the zn-step range L > 0",
        ),
        (lambda: tune_fopdt(FOPDT(1.0, 1.0, 4.0), "cohen-coon", structure="pd"), NotApplicableError, "Td = -"),
        (lambda: tune_fopdt(LAG, "simc", structure="pi", tau_c=-1.0), NotApplicableError, "tau_c must be a positive"),
        (lambda: tune(PLANT, "rootlocus", structure="pi", overshoot=5), NotApplicableError, "missing settling_time"),
        (lambda: tune(PLANT, "zn-step", filter_ratio=0.0), NotApplicableError, "filter_ratio"),
        (lambda: tune(PLANT, "zn-step", identification="eyeball"), NotApplicableError, "unknown identification method"),
        (lambda: tune(LAG, "zn-step"), PlantError, "tune_fopdt"),
        (
            lambda: tune(Plant(np.eye(2) * -1, np.eye(2), np.eye(2), np.zeros((2, 2))), "zn-step"),
            PlantError,
            "subsystem",
        ),
    ],
    ids=[
        "unknown-rule",
        "structure",
        "option",
        "variant",
        "bad-structure",
        "integrating",
        "msd",
        "no-dead-time",
        "cohen-coon-pd",
        "tau-c",
        "rootlocus-spec",
        "filter",
        "identification",
        "fopdt-to-tune",
        "mimo",
    ],
)
def test_errors(call, error: type[Exception], match: str) -> None:
    with pytest.raises(error, match=match):
        call()


def test_rule_table_contents() -> None:
    assert rule_ids() == [
        "zn-step",
        "zn-ultimate",
        "chr-setpoint-0",
        "chr-setpoint-20",
        "chr-load-0",
        "chr-load-20",
        "cohen-coon",
        "amigo",
        "simc",
        "imc",
        "tyreus-luyben",
        "zn-frequency",
        "rootlocus",
    ]
    assert get_rule("zn-step").variant == "zn1942"
    assert get_rule("zn-ultimate").variant == "classic"
    assert get_rule("chr-load-20").variant == "chr1952"
    for rule_id, variants in RULES.items():
        for rule in variants:
            assert rule.id == rule_id
            assert rule.source and rule.name
            assert rule.structures == frozenset(rule.formulas)
    printed = get_rule("chr-setpoint-20", "thesis-printed")
    assert "AS PRINTED" in printed.source and "MISPRINTED" in printed.notes
    assert "1942" in get_rule("zn-step").source and "1952" in get_rule("chr-load-0").source


def test_applicable_rules() -> None:
    integrating = Plant.from_tf([1.0], np.polymul([0.1, 1.0], [0.2, 1.0, 0.0]))
    assert applicable_rules(integrating) == ["zn-ultimate", "tyreus-luyben"]
    assert applicable_rules(integrating, "p") == ["zn-ultimate", "rootlocus"]
    fopdt = applicable_rules(PLANT, "pid")
    assert fopdt == [
        "zn-step",
        "zn-ultimate",
        "chr-setpoint-0",
        "chr-setpoint-20",
        "chr-load-0",
        "chr-load-20",
        "cohen-coon",
        "amigo",
        "imc",
        "tyreus-luyben",
    ]
    assert "simc" in applicable_rules(PLANT, "pi") and "zn-frequency" in applicable_rules(PLANT, "pi")
    assert "zn-ultimate" not in applicable_rules(Plant.from_tf([1.0], [0.3, 0.5, 100.0]), "p")
    assert applicable_rules(LAG, "pd") == ["cohen-coon"]


def test_rules_on_one_plant_identify_its_model_once(monkeypatch):
    """The FOPDT model and the ultimate point are computed once per plant and shared by the rules."""
    from pidsynth.synthesis.classical import rules as rules_module

    monkeypatch.setattr(rules_module, "_model_cache", type(rules_module._model_cache)())
    counts = {"fopdt": 0, "ultimate": 0}
    identify, ultimate = rules_module.identify_plant_fopdt, rules_module.ultimate_point

    def counted_identify(*args, **kwargs):
        counts["fopdt"] += 1
        return identify(*args, **kwargs)

    def counted_ultimate(*args, **kwargs):
        counts["ultimate"] += 1
        return ultimate(*args, **kwargs)

    monkeypatch.setattr(rules_module, "identify_plant_fopdt", counted_identify)
    monkeypatch.setattr(rules_module, "ultimate_point", counted_ultimate)
    lag3 = Plant.from_tf([1.0], np.poly([-1.0, -2.0, -4.0]))
    first = {
        rule: tune(lag3, rule, structure="pi")
        for rule in ("zn-step", "chr-setpoint-0", "amigo", "zn-ultimate", "tyreus-luyben")
    }
    assert counts == {"fopdt": 1, "ultimate": 1}
    # the same numbers in a new plant object share the entry; other numbers or another method do not
    again = tune(Plant.from_tf([1.0], np.poly([-1.0, -2.0, -4.0])), "zn-step", structure="pi")
    assert counts == {"fopdt": 1, "ultimate": 1}
    assert again.gains == first["zn-step"].gains
    tune(Plant.from_tf([1.0], np.poly([-1.0, -2.0, -5.0])), "zn-step", structure="pi")
    tune(lag3, "zn-step", structure="pi", identification="two-point")
    assert counts["fopdt"] == 3


def test_shared_models_give_the_gains_of_a_fresh_computation(monkeypatch):
    from pidsynth.synthesis.classical import rules as rules_module

    lag3 = Plant.from_tf([1.0], np.poly([-1.0, -2.0, -4.0]))
    tune(lag3, "amigo", structure="pid")
    assert ("fopdt", rules_module._plant_key(lag3), "tangent") in rules_module._model_cache
    warm = tune(lag3, "amigo", structure="pid")  # the shared model
    monkeypatch.setattr(rules_module, "_CACHE_SIZE", 0)
    monkeypatch.setattr(rules_module, "_model_cache", type(rules_module._model_cache)())
    cold = tune(lag3, "amigo", structure="pid")
    assert warm.gains == cold.gains


def test_an_unknown_variant_names_the_rule_s_variants() -> None:
    with pytest.raises(
        NotApplicableError, match=r"rule 'zn-ultimate' has no variant 'old'; its variants are .*textbook"
    ):
        tune_fopdt(LAG, "zn-ultimate", variant="old")
