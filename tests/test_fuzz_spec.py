"""Fuzzing the spec loader: every input ends in a one-line SpecError or a valid spec.

Hypothesis runs derandomized (the same examples on every run, as CI needs);
``PIDSYNTH_FUZZ_EXAMPLES`` raises the number of examples for a longer local hunt.
The properties: loading a spec and resolving it into a synthesis problem either
succeeds or raises a pidsynth ``ValueError`` whose message is one line of the form
``FILE:LINE:COL: field: message``; no other exception escapes, nothing hangs, and
the command line answers the same input with exit code 2 and one stderr line.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import string
import time
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from pidsynth.cli import main
from pidsynth.errors import PidsynthError, SpecError
from pidsynth.pipeline import problem_from_spec
from pidsynth.spec import parse_spec
from pidsynth.spec.reader import format_path

FUZZ = settings(
    derandomize=True,
    max_examples=int(os.environ.get("PIDSYNTH_FUZZ_EXAMPLES", 25)),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    database=None,
)
# the command line costs more per example: a third as many
FUZZ_CLI = settings(FUZZ, max_examples=max(FUZZ.max_examples // 3, 5))
SOURCE = "fuzz.yaml"
LOCATED = re.compile(r"^fuzz\.yaml(:\d+:\d+)?: ")  # a whole-problem error has no line
SECONDS = 5.0  # any single input is answered well within this (generous for a loaded CI machine)

BASE: dict[str, Any] = {
    "schema": 1,
    "name": "fuzz",
    "plant": {"fopdt": {"K": 2, "T": "1 s", "L": "0.2 s"}},
    "sample_time": "10 ms",
    "controller": {
        "method": "tustin",
        "loops": [
            {
                "name": "y",
                "output": 0,
                "input": 0,
                "structure": "pid",
                "derivative_filter": {"ratio": 10},
                "bounds": {"kp": [0.01, 100]},
                "gains": {"kp": 1.25, "ki": 1.25, "kd": 0.1},
            }
        ],
    },
    "scenarios": [{"name": "step", "type": "reference_step", "loop": "y", "size": 1}],
    "horizon": "6 s",
    "requirements": [
        {"type": "overshoot", "limit": "10 %"},
        {"type": "settling_time", "limit": "2 s", "band": "2 %"},
        {"type": "gain_margin", "limit": "6 dB"},
        {"type": "phase_margin", "limit": "45 deg"},
        {"type": "ms", "limit": 1.8},
    ],
    "objective": {"type": "iae", "effort_weight": 0.0},
    "start": {"rules": ["amigo", "simc"], "multistart": 0, "seed": 0},
    "solver": {"max_iterations": 100, "time_limit": "30 s", "tolerance": 1e-8, "frequency_points": 60},
    "verification": {"frequency_points": 500, "oversample": 2, "tolerance": 1e-3},
    "outputs": {"export": ["json"], "report": False},
}

# Values that are wrong somewhere, off by orders of magnitude, or degenerate.
ODD_VALUES = [
    None,
    True,
    False,
    "",
    "abc",
    [],
    {},
    [1, 2],
    {"a": 1},
    0,
    -1,
    1e308,
    -1e308,
    1e-308,
    5e-324,
    math.nan,
    math.inf,
    -math.inf,
    10**400,
    "20 ks",
    "20 kms",
    "1e999 s",
    "1e-999 s",
    "-1 s",
    "0 s",
    "1 ns",
    "1000000 s",
    "1e-9 s",
    "20 ms",
    "5 %",
    "nan",
    "inf",
    "45 deg",
    "6 dB",
    "2 A",
    "10 um",
    "1/(s+1)",
    "s^2/(s+1)",
    "0",
    "exp(s)",
    "((((s))))",
    "fopdt:K=0,T=1,L=0",
    2**63,
    -(2**63),
    1.5,
]


def _dump(data: Any) -> str:
    """YAML text of plain data: JSON layout (a YAML 1.2 subset) with YAML's .nan and .inf."""

    def encode(value: Any) -> Any:
        if isinstance(value, dict):
            return {k: encode(v) for k, v in value.items()}
        if isinstance(value, list):
            return [encode(v) for v in value]
        if isinstance(value, float) and not math.isfinite(value):
            return f"@@{'.nan' if math.isnan(value) else '.inf' if value > 0 else '-.inf'}@@"
        return value

    text = json.dumps(encode(data), indent=2, ensure_ascii=False)
    return re.sub(r'"@@(-?\.(?:nan|inf))@@"', r"\1", text) + "\n"


def _leaves(data: Any, path: tuple = ()) -> list[tuple]:
    """Every path (to leaves and to inner nodes) of a nested dict/list."""
    out = [path] if path else []
    if isinstance(data, dict):
        for key, value in data.items():
            out += _leaves(value, path + (key,))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            out += _leaves(value, path + (index,))
    return out


PATHS = _leaves(BASE)


def _copy(data: Any) -> Any:
    if isinstance(data, dict):
        return {k: _copy(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_copy(v) for v in data]
    return data


def _replace(data: Any, path: tuple, value: Any) -> Any:
    data = _copy(data)
    node = data
    for element in path[:-1]:
        node = node[element]
    node[path[-1]] = value
    return data


def _delete(data: Any, path: tuple) -> Any:
    data = _copy(data)
    node = data
    for element in path[:-1]:
        node = node[element]
    del node[path[-1]]
    return data


def _load(text: str) -> object | None:
    """Load and resolve; returns the Problem, or None after checking the error is one located line."""
    start = time.perf_counter()
    try:
        return problem_from_spec(parse_spec(text, source=SOURCE))
    except ValueError as exc:
        assert isinstance(exc, PidsynthError), f"{type(exc).__name__} escaped: {exc}"
        message = exc.one_line() if isinstance(exc, SpecError) else str(exc)
        assert "\n" not in message, message
        assert isinstance(exc, SpecError), f"{type(exc).__name__} instead of a SpecError: {message}"
        assert LOCATED.match(message), message
        return None
    finally:
        assert time.perf_counter() - start < SECONDS, "an input took too long"


# ------------------------------------------------------------------------------ the base is valid
def test_the_base_spec_is_valid():
    problem = _load(_dump(BASE))
    assert problem is not None and problem.dt == pytest.approx(0.01)


# ------------------------------------------------------------------------------ mutations
@FUZZ
@given(path=st.sampled_from(PATHS), value=st.sampled_from(ODD_VALUES))
def test_an_odd_value_anywhere_is_a_located_error_or_valid(path, value):
    _load(_dump(_replace(BASE, path, value)))


@FUZZ
@given(path=st.sampled_from(PATHS), value=st.sampled_from([None, [], {}, [[1]], {"x": {"y": 1}}, True]))
def test_a_wrong_type_is_reported_at_its_field(path, value):
    """A list, mapping, boolean or null where a scalar belongs: the error names that field or its section."""
    try:
        problem_from_spec(parse_spec(_dump(_replace(BASE, path, value)), source=SOURCE))
    except SpecError as exc:
        assert LOCATED.match(exc.one_line()) and "\n" not in exc.one_line()
        written = format_path(path)
        assert exc.field is not None, exc.one_line()
        # the field is the mutated value, an item inside it, or the section that holds it
        assert written.startswith(exc.field) or exc.field.startswith(written), (written, exc.one_line())


@FUZZ
@given(path=st.sampled_from([p for p in PATHS if isinstance(p[-1], str)]))
def test_a_missing_key_is_a_located_error_or_a_default(path):
    _load(_dump(_delete(BASE, path)))


def _sections(data: Any, path: tuple = ()) -> list[tuple]:
    out = [path] if isinstance(data, dict) else []
    if isinstance(data, dict):
        for key, value in data.items():
            out += _sections(value, path + (key,))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            out += _sections(value, path + (index,))
    return out


SECTIONS = _sections(BASE)


def _typos(word: str) -> st.SearchStrategy[str]:
    """One deleted, doubled or swapped character of ``word``."""

    def edit(index: int, kind: int) -> str:
        i = index % len(word)
        if kind == 0:
            return word[:i] + word[i + 1 :]
        if kind == 1:
            return word[:i] + word[i] + word[i:]
        j = min(i + 1, len(word) - 1)
        chars = list(word)
        chars[i], chars[j] = chars[j], chars[i]
        return "".join(chars)

    return st.builds(edit, st.integers(0, 40), st.integers(0, 2))


@FUZZ
@given(st.data())
def test_a_misspelt_key_gets_a_did_you_mean(data):
    section = data.draw(st.sampled_from(SECTIONS))
    node = BASE
    for element in section:
        node = node[element]
    key = data.draw(
        st.sampled_from([k for k in node if len(k) >= 5]) if any(len(k) >= 5 for k in node) else st.just(None)
    )
    if key is None:
        return
    typo = data.draw(_typos(key))
    if typo == key:
        return
    spec = _copy(BASE)
    target = spec
    for element in section:
        target = target[element]
    target[typo] = target.pop(key)
    with pytest.raises(SpecError) as info:
        parse_spec(_dump(spec), source=SOURCE)
    message = info.value.one_line()
    assert LOCATED.match(message) and "\n" not in message
    assert f"unknown key {typo!r}" in message and f"did you mean {key!r}?" in message, message


@FUZZ
@given(path=st.sampled_from(PATHS), key=st.text(string.ascii_letters + "_", min_size=1, max_size=12))
def test_an_unknown_key_is_refused(path, key):
    spec = _copy(BASE)
    node = spec
    for element in path[:-1]:
        node = node[element]
    if not isinstance(node, dict) or key in node:
        return
    node[key] = 1
    with pytest.raises(SpecError, match=rf"unknown key {re.escape(repr(key))}") as info:
        parse_spec(_dump(spec), source=SOURCE)
    assert LOCATED.match(info.value.one_line())


# ------------------------------------------------------------------------------ plants
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**30), 10**30),
    st.sampled_from([0, 0.0, -0.0, 1e-300, 1e300, 5e-324, 1.7976931348623157e308]),
)


@FUZZ
@given(K=NUMBERS, T=NUMBERS, L=NUMBERS)
def test_fopdt_with_any_numbers(K, T, L):
    _load(_dump(_replace(BASE, ("plant",), {"fopdt": {"K": K, "T": T, "L": L}})))


@FUZZ
@given(num=st.lists(NUMBERS, min_size=0, max_size=6), den=st.lists(NUMBERS, min_size=0, max_size=6))
def test_transfer_function_with_any_coefficients(num, den):
    """Zero, improper, non-finite and badly scaled transfer functions."""
    _load(_dump(_replace(BASE, ("plant",), {"transfer_function": {"num": num, "den": den}})))


MATRIX = st.integers(0, 3).flatmap(
    lambda rows: st.lists(
        st.lists(st.one_of(st.sampled_from([0, 1, -1, 1e300, -1e-300]), st.floats(-10, 10)), min_size=0, max_size=3),
        min_size=rows,
        max_size=rows,
    )
)


def _empty_state_space_fixed() -> bool:
    """Whether spec/plant.py refuses an empty state-space model (patch J-spec-plant-degenerate)."""
    try:
        parse_spec("plant: {state_space: {A: [], B: [], C: [], D: []}}\n")
    except SpecError:
        return True
    except IndexError:
        return False
    return False


@FUZZ
@given(A=MATRIX, B=MATRIX, C=MATRIX, D=MATRIX)
def test_state_space_with_any_dimensions(A, B, C, D):
    if not _empty_state_space_fixed():
        assume(C or D)  # no outputs and an empty D hit an IndexError before that patch
    _load(_dump(_replace(BASE, ("plant",), {"state_space": {"A": A, "B": B, "C": C, "D": D}})))


@pytest.mark.xfail(
    not _empty_state_space_fixed(),
    raises=IndexError,
    strict=True,
    reason="spec/plant.py indexes D[0] of an empty D; patch J-spec-plant-degenerate",
)
def test_an_empty_state_space_is_refused():
    with pytest.raises(SpecError, match=r"plant\.state_space\.A: expected at least one state"):
        parse_spec("plant: {state_space: {A: [], B: [], C: [], D: []}}\n", source=SOURCE)


def _zero_tf_refused() -> bool:
    try:
        problem_from_spec(parse_spec("plant: {transfer_function: {num: [0], den: [1, 1]}}\n"))
    except SpecError:
        return True
    return False


@pytest.mark.xfail(
    not _zero_tf_refused(),
    strict=True,
    reason="a zero transfer function loads (then divides by zero); patch J-spec-plant-degenerate",
)
@pytest.mark.parametrize(
    "plant",
    [
        "{transfer_function: {num: [0], den: [1, 1]}}",
        "{transfer_function: {num: [0, 0], den: [1, 2, 1]}}",
        "{state_space: {A: [[-1]], B: [[0]], C: [[1]], D: [[0]]}}",
    ],
)
def test_a_zero_gain_plant_is_refused(plant):
    with pytest.raises(SpecError, match=r"identically zero") as info:
        problem_from_spec(parse_spec(f"plant: {plant}\n", source=SOURCE))
    assert LOCATED.match(info.value.one_line())


@FUZZ
@given(expression=st.text(alphabet="s0123456789.e+-*/^()exp ", max_size=40))
def test_plant_expression_from_random_tokens(expression):
    _load(_dump(_replace(BASE, ("plant",), {"expression": expression})))


# ------------------------------------------------------------------------------ random documents
YAML_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.floats(),
    st.text(max_size=12),
    st.sampled_from(["1/(s+1)", "20 ms", "5 %", "plant", "expression", "loops"]),
)
KEYS = st.one_of(
    st.sampled_from(list(BASE) + ["expression", "fopdt", "loops", "type", "limit"]),
    st.text(string.ascii_lowercase + "_", min_size=1, max_size=10),
)
DOCUMENTS = st.recursive(
    YAML_SCALARS,
    lambda children: st.one_of(st.lists(children, max_size=4), st.dictionaries(KEYS, children, max_size=5)),
    max_leaves=25,
)


@FUZZ
@given(document=st.dictionaries(KEYS, DOCUMENTS, max_size=6))
def test_random_yaml_documents(document):
    _load(_dump(document))


@FUZZ
@given(text=st.text(max_size=200))
def test_random_text(text):
    _load(text)


@FUZZ
@given(text=st.text(alphabet="plant:expression{}[]-&*!|>'\"\n\t #%@`,?1s()/", max_size=120))
def test_random_yaml_punctuation(text):
    _load(text)


# ------------------------------------------------------------------------------ bounded sizes
@pytest.mark.parametrize(
    "text, message",
    [
        ("plant: " + "[" * 5000 + "]" * 5000 + "\n", r"nest more than 64 levels"),
        ("plant: " + "{a: " * 5000 + "1" + "}" * 5000 + "\n", r"nest more than 64 levels"),
        ("plant: {expression: '" + "(" * 5000 + "s" + ")" * 5000 + "'}\n", r"more than 10000|nests more than"),
        ("plant: {expression: '" + "(" * 200 + "s" + ")" * 200 + "'}\n", r"nests more than 100 levels"),
        ("plant: {expression: '" + "-" * 3000 + "1/(s+1)'}\n", r"nests more than 100 levels"),
        ("plant: {expression: '1/(s+1)^1000000'}\n", r"exponent 1000000 is larger than 64"),
        ("plant: {expression: '1/((s+1)^64)^64'}\n", r"degree 128, more than 64"),
        ("plant: {expression: '" + "(s+1)*" * 1500 + "1'}\n", r"more than 10000 characters|degree 65"),
        ("plant: {expression: '1/(" + "(s+1)*" * 100 + "1)'}\n", r"degree 65, more than 64"),
        ("plant: {expression: '1e-999999999/(s+1)'}\n", r"underflows double precision"),
        ("plant: {expression: '1e999999999/(s+1)'}\n", r"overflows double precision"),
        ("plant: {expression: '1/(s+" + "9" * 5000 + ")'}\n", r"more than 64 digits"),
        ("plant: {fopdt: {K: 1" + "0" * 400 + ", T: 1 s, L: 0 s}}\n", r"too large for double precision"),
        ("plant: {fopdt: {K: 1, T: '1" + "0" * 400 + " s', L: 0 s}}\n", r"finite"),
        (
            "plant: {expression: '1/(s+1)'}\nsample_time: " + "9" * 5000 + "\n",
            r"cannot read .* as an integer \(5000 digits\)",
        ),
        (
            "a: &a [1,1,1,1,1,1,1,1,1,1]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a,*a]\n"
            "c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b,*b]\nd: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c,*c]\n"
            "e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d,*d]\nf: [*e,*e,*e,*e,*e,*e,*e,*e,*e]\n",
            r"more than 100000 values",
        ),
    ],
)
def test_huge_inputs_are_refused_quickly(text, message):
    start = time.perf_counter()
    with pytest.raises(SpecError, match=message) as info:
        problem_from_spec(parse_spec(text, source=SOURCE))
    assert LOCATED.match(info.value.one_line()) and "\n" not in info.value.one_line()
    assert time.perf_counter() - start < SECONDS


# ------------------------------------------------------------------------------ units and magnitudes
@pytest.mark.parametrize(
    "field, value, message",
    [
        ("sample_time", "20 ks", r"sample_time: unknown unit 'ks'.*time units are s, ms"),
        ("sample_time", "20 mS", r"did you mean 'ms'\?"),
        ("sample_time", "1e-400 s", r"underflows double precision"),
        ("sample_time", ".nan", r"expected a finite time, found NaN"),
        ("sample_time", ".inf", r"expected a finite time"),
        ("sample_time", "-10 ms", r"expected a time > 0 s"),
        ("sample_time", "0 s", r"expected a time > 0 s"),
        ("horizon", "1 ms", r"horizon: expected a horizon of at least two samples"),
        ("sample_time", "100 s", r"horizon: expected a horizon of at least two samples"),
    ],
)
def test_times_off_by_orders_of_magnitude(field, value, message):
    text = _dump(_replace(BASE, (field,), "PLACEHOLDER")).replace('"PLACEHOLDER"', value)
    with pytest.raises(SpecError, match=message) as info:
        problem_from_spec(parse_spec(text, source=SOURCE))
    assert LOCATED.match(info.value.one_line())


# ------------------------------------------------------------------------------ safety
@pytest.mark.parametrize(
    "text",
    [
        "plant: !!python/object/apply:os.system ['touch pwned']\n",
        "plant: !!python/object:os.system {}\n",
        "plant: {expression: !!python/name:os.system ''}\n",
        "plant: {expression: !!python/object/new:str ['1/(s+1)']}\n",
        "!!python/object/apply:os.system ['touch pwned']\n",
        "plant: !custom {expression: '1/(s+1)'}\n",
        "plant: {expression: !!binary MS8ocysxKQ==}\n",
    ],
)
def test_python_tags_are_refused_and_never_run(text, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SpecError, match=r"unsupported YAML tag") as info:
        parse_spec(text, source=SOURCE)
    assert LOCATED.match(info.value.one_line()) and "\n" not in info.value.one_line()
    assert list(tmp_path.iterdir()) == []


def test_the_expression_parser_never_evaluates_python(monkeypatch):
    import builtins

    def forbidden(*args, **kwargs):
        raise AssertionError("eval/exec/compile called on a plant expression")

    for name in ("eval", "exec", "compile"):
        monkeypatch.setattr(builtins, name, forbidden)
    for text in ("__import__('os').system('true')", "(lambda: 1)()", "s.__class__", "1/(s+1)"):
        try:
            problem_from_spec(parse_spec(_dump(_replace(BASE, ("plant",), {"expression": text})), source=SOURCE))
        except SpecError as exc:
            assert LOCATED.match(exc.one_line())


# ------------------------------------------------------------------------------ the command line
def _cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@FUZZ_CLI
@given(path=st.sampled_from(PATHS), value=st.sampled_from(ODD_VALUES))
def test_cli_validate_gives_exit_2_and_one_line(path, value, tmp_path_factory):
    spec = tmp_path_factory.mktemp("fuzz") / "spec.yaml"
    spec.write_text(_dump(_replace(BASE, path, value)), encoding="utf-8")
    code, out, err = _cli(["validate", str(spec)])
    assert code in (0, 2), (code, err)
    if code == 2:
        assert err.count("\n") == 1 and "Traceback" not in err, err
        assert err.startswith(f"{spec}:"), err
    else:
        assert err == "" and "ok" in out


@pytest.mark.parametrize(
    "text",
    [
        "plant: {expression: '1/(s+1)^100'}\n",
        "plant: {expression: '" + "(" * 300 + "s" + ")" * 300 + "'}\n",
        "plant: " + "[" * 300 + "]" * 300 + "\n",
        "plant: {fopdt: {K: 1" + "0" * 400 + ", T: 1 s, L: 0 s}}\n",
        "plant: !!python/object/apply:os.system ['true']\n",
        "plant: {expression: '1/(s+1)'}\nsample_time: 20 ks\n",
        "plant: {expression: 's^2/(s+1)'}\n",
        "plant: {state_space: {A: [[1, 2]], B: [[1]], C: [[1]], D: [[0]]}}\n",
        "\t plant: x\n",
        "",
    ],
)
@pytest.mark.parametrize("command", ["validate", "run"])
def test_cli_bad_specs_exit_2_with_one_line(text, command, tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text(text, encoding="utf-8")
    code, _out, err = _cli(
        [command, str(spec), "--out", str(tmp_path / "out"), "--quiet"] if command == "run" else [command, str(spec)]
    )
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err and err.startswith(f"{spec}:"), err
    assert not (tmp_path / "out").exists()


def _sample_time_sanity() -> bool:
    import pidsynth.pipeline as pipeline

    return hasattr(pipeline, "_MIN_SAMPLES")


@pytest.mark.xfail(
    not _sample_time_sanity(),
    strict=True,
    raises=AssertionError,
    reason="a sample time of a few samples per horizon is synthesized (patch J-pipeline-run-spec)",
)
@pytest.mark.parametrize("sample_time", ["20 s", "2 s"])
def test_a_sample_time_in_the_wrong_unit_is_refused(monkeypatch, sample_time):
    """20 s meant as 20 ms: the default 20 s horizon of a 1 s plant holds 2 samples."""
    import pidsynth.pipeline as pipeline

    def started(*args, **kwargs):
        raise AssertionError("the synthesis started")

    monkeypatch.setattr(pipeline, "synthesize", started)
    spec = parse_spec(
        f"plant: {{expression: '1/(s+1)'}}\nsample_time: {sample_time}\nrequirements: [{{type: ms, limit: 1.6}}]\n",
        source=SOURCE,
    )
    with pytest.raises(SpecError, match=r"sample_time: the sample time .* fewer than 20: is the unit right") as info:
        pipeline.run_spec(spec)
    assert LOCATED.match(info.value.one_line()) and info.value.line == 2


def _integer_limits() -> bool:
    try:
        parse_spec("plant: {expression: '1/(s+1)'}\nsolver: {frequency_points: 100000000}\n")
    except SpecError:
        return True
    return False


@pytest.mark.xfail(
    not _integer_limits(),
    strict=True,
    raises=pytest.fail.Exception,
    reason="sizes that would build a huge NLP load (patch J-schema-integer-limits)",
)
@pytest.mark.parametrize(
    "section, key",
    [
        ("solver", "frequency_points"),
        ("solver", "max_iterations"),
        ("verification", "frequency_points"),
        ("verification", "oversample"),
    ],
)
def test_sizes_that_would_hang_the_synthesis_are_refused(section, key):
    with pytest.raises(SpecError, match=rf"{section}\.{key}: expected an integer .*<= \d+, found 10000000000"):
        parse_spec(f"plant: {{expression: '1/(s+1)'}}\n{section}: {{{key}: 10000000000}}\n", source=SOURCE)


@pytest.mark.parametrize(
    "extra, message",
    [
        ("objective: {type: iea}", r"objective\.type: .*found 'iea'; did you mean 'iae'\?"),
        ("controller: {loops: [{output: 0, structure: pdi}]}", r"structure: .*found 'pdi'; did you mean 'pid'\?"),
        ("controller: {method: tustn}", r"controller\.method: .*did you mean 'tustin'\?"),
        ("requirements: [{type: overshot, limit: 5 %}]", r"did you mean 'overshoot'\?"),
        ("start: {rules: [amgio]}", r"start\.rules\[0\]: unknown rule 'amgio'; did you mean 'amigo'\?"),
        ("controller: {loops: [{output: positon}]}", r"no output named 'positon'.*did you mean 'position'\?"),
    ],
)
def test_misspelt_values_get_a_did_you_mean(extra, message):
    text = "plant: {expression: '1/(s+1)', outputs: [position], inputs: [current]}\n" + extra + "\n"
    with pytest.raises(SpecError, match=message) as info:
        problem_from_spec(parse_spec(text, source=SOURCE))
    assert LOCATED.match(info.value.one_line())
