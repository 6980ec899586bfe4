"""pytest plugin: every requirement of every spec file becomes a test item.

Installed with pidsynth (entry point ``pytest11``). pytest collects files
named like ``--pidsynth-specs`` (default ``*.pidsynth.yaml``) among the paths
it walks; a glob with a directory part (``--pidsynth-specs 'specs/*.yaml'``)
is also expanded from the invocation directory. Each requirement instance is
one item, ``stage.pidsynth.yaml::x::overshoot`` (``::step-x`` appended when
the requirement applies to one loop in several scenarios).

Modes (``--pidsynth-mode``):

``check`` (default)
    Re-verify the controller stored in the spec (loop ``gains`` or
    ``check: {result: result.json}``) on the spec's current plant, without
    optimizing. Items of a spec without a stored controller are skipped.
``synthesize``
    Run the synthesis once per spec and check its verified result (slow).
    Items carry the marker ``pidsynth_synthesize`` (deselect with
    ``-m "not pidsynth_synthesize"``).

A spec with a ``robust`` section (several plant models) keeps one item per
requirement instance: it checks the requirement on every optimization model
and reports the worst one, e.g. ``x: overshoot 7.2 % > limit 5 % (scenario
step-x) on model heavy-soft-weak``. (The Monte Carlo check is part of
``pidsynth run``'s result, not of the items.)

A spec whose plant is a ``model`` checks each time-domain item twice, on the
linearization and on the nonlinear equations with the deployed recurrence in
the loop; the item passes only when both hold, and a nonlinear failure reads
``level2: overshoot 10.2 % > limit 10 % (scenario step-y2) on the nonlinear
model``. Frequency-domain items are checked on the linearization only.

Every item carries the marker ``pidsynth``. The fixture ``pidsynth_result``
gives hand-written tests the same per-session cache.
"""

from __future__ import annotations

import fnmatch
import glob
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

from pidsynth.constraints.frequency_domain import Stability
from pidsynth.errors import PidsynthError, SpecError
from pidsynth.pipeline import problem_from_spec, run_spec
from pidsynth.spec import load_spec, resolve
from pidsynth.synthesis.result import SynthesisResult
from pidsynth.testing import (
    CheckResult,
    check_design,
    describe_finding,
    finding_of,
    has_stored_design,
    nonlinear_finding,
    stored_design,
    worst_model,
)

if TYPE_CHECKING:
    from _pytest._code.code import TerminalRepr, TracebackStyle

DEFAULT_GLOB = "*.pidsynth.yaml"
MODES = ("check", "synthesize")

#: A spec file's outcome: its CheckResult (check mode) or SynthesisResult (synthesize mode);
#: None in check mode for a spec without a stored controller.
Outcome = CheckResult | SynthesisResult | None

_CACHE_KEY = pytest.StashKey[dict[tuple[str, str], Outcome | Exception]]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("pidsynth", "pidsynth constraint checks")
    group.addoption(
        "--pidsynth-specs",
        action="store",
        default=None,
        metavar="GLOB",
        help=f"spec files to collect (default {DEFAULT_GLOB!r}, or the ini value pidsynth_specs)",
    )
    group.addoption(
        "--pidsynth-mode",
        action="store",
        default=None,
        choices=MODES,
        help="check: re-verify stored controllers (default); synthesize: optimize, then check",
    )
    parser.addini(
        "pidsynth_specs", f"glob of pidsynth spec files to collect (default {DEFAULT_GLOB})", default=DEFAULT_GLOB
    )
    parser.addini("pidsynth_mode", "check or synthesize (default check)", default="check")


def _pattern(config: pytest.Config) -> str:
    return config.getoption("pidsynth_specs") or config.getini("pidsynth_specs") or DEFAULT_GLOB


def _mode(config: pytest.Config) -> str:
    mode = config.getoption("pidsynth_mode") or config.getini("pidsynth_mode") or "check"
    if mode not in MODES:
        raise pytest.UsageError(f"pidsynth_mode must be 'check' or 'synthesize', found {mode!r}")
    return mode


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "pidsynth: a requirement of a pidsynth spec file")
    config.addinivalue_line("markers", "pidsynth_synthesize: runs a pidsynth synthesis (slow)")
    config.stash[_CACHE_KEY] = {}
    pattern = config.getoption("pidsynth_specs")
    if pattern and ("/" in pattern or "\\" in pattern):
        # pytest only visits the paths it walks; a glob with a directory names its files itself
        base = Path(config.invocation_params.dir)
        extra = sorted(glob.glob(str(base / pattern), recursive=True))
        config.args[:] = [*config.args, *(p for p in extra if p not in config.args)]


def _matches(path: Path, config: pytest.Config) -> bool:
    pattern = _pattern(config)
    if "/" in pattern or "\\" in pattern:
        base = Path(config.invocation_params.dir)
        return any(Path(p).resolve() == path.resolve() for p in glob.glob(str(base / pattern), recursive=True))
    return fnmatch.fnmatch(path.name, pattern)


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> pytest.Collector | None:
    if file_path.suffix in (".yaml", ".yml") and _matches(file_path, parent.config):
        return SpecFile.from_parent(parent, path=file_path)
    return None


# ---------------------------------------------------------------------- shared, cached work
def _cached(config: pytest.Config, path: Path, mode: str) -> Outcome:
    """The CheckResult (check) or SynthesisResult (synthesize) of a spec file, once per session."""
    cache = config.stash[_CACHE_KEY]
    key = (str(path.resolve()), mode)
    if key not in cache:
        try:
            cache[key] = _compute(path, mode)
        except Exception as exc:
            cache[key] = exc
    value = cache[key]
    if isinstance(value, Exception):
        raise value
    return value


def _compute(path: Path, mode: str) -> Outcome:
    spec = load_spec(path)
    if mode == "check":
        if not has_stored_design(spec):
            return None
        return check_design(spec)

    return run_spec(spec)


@pytest.fixture(scope="session")
def pidsynth_result(request: pytest.FixtureRequest) -> Callable[..., CheckResult | SynthesisResult]:
    """A function ``(spec_path, mode=None)`` giving the spec's verified result, cached per session.

    ``mode="check"`` (the default unless ``--pidsynth-mode synthesize``) returns a
    :class:`pidsynth.testing.CheckResult`, ``"synthesize"`` a ``SynthesisResult``;
    both go into :func:`pidsynth.testing.assert_meets`.
    """
    config = request.config

    def get(spec: str | Path, mode: str | None = None) -> CheckResult | SynthesisResult:
        chosen = mode or _mode(config)
        if chosen not in MODES:
            raise ValueError(f"expected mode 'check' or 'synthesize', found {chosen!r}")
        path = Path(spec)
        if not path.is_absolute():
            path = Path(config.rootpath) / path
        outcome = _cached(config, path, chosen)
        if outcome is None:  # check mode, no stored controller
            stored_design(path)  # raises the SpecError that says what is missing
            raise SpecError(f"{path} stores no controller to check", file=str(path))
        return outcome

    return get


# ---------------------------------------------------------------------- collection
class SpecCollectionError(Exception):
    """A spec that cannot be read or resolved (shown as its one-line message)."""


class SpecFile(pytest.File):
    """A spec file: one :class:`RequirementItem` per requirement instance."""

    def collect(self) -> Iterator[pytest.Item]:
        try:
            entries = list(_instances(self.path))
        except (PidsynthError, ValueError, OSError) as exc:
            text = exc.one_line() if isinstance(exc, SpecError) else f"{self.path}: {exc}"
            raise SpecCollectionError(text) from exc
        mode = _mode(self.config)
        for name, index, label in entries:
            item = RequirementItem.from_parent(self, name=name, index=index, label=label, mode=mode)
            item.add_marker(pytest.mark.pidsynth)
            if mode == "synthesize":
                item.add_marker(pytest.mark.pidsynth_synthesize)
            yield item

    def repr_failure(
        self, excinfo: pytest.ExceptionInfo[BaseException], style: TracebackStyle | None = None
    ) -> str | TerminalRepr:
        if isinstance(excinfo.value, SpecCollectionError):
            return str(excinfo.value)
        return super().repr_failure(excinfo)


def _instances(path: Path) -> Iterator[tuple[str, int, str]]:
    """(item name, index into the verdict, spec label) in the verifier's order."""
    spec = load_spec(path)
    problem = problem_from_spec(spec)
    labels = [r.spec.label for r in resolve(spec).requirements]
    reqs = list(zip(problem.requirements, labels))
    if not any(isinstance(r, Stability) for r in problem.requirements):
        reqs.append((Stability(0.0), "stability"))  # the verifier always checks it
    rows = []
    for req, label in reqs:
        instances = req.instances(problem)
        per_loop: dict[int | None, int] = {}
        for inst in instances:
            per_loop[inst.loop] = per_loop.get(inst.loop, 0) + 1
        for inst in instances:
            parts = [] if inst.loop is None else [problem.loops[inst.loop].name]
            parts.append(label)
            if inst.scenario is not None and per_loop[inst.loop] > 1:
                parts.append(inst.scenario)
            rows.append(("::".join(parts), label))
    seen: dict[str, int] = {}
    for index, (name, label) in enumerate(rows):
        count = seen.get(name, 0)
        seen[name] = count + 1
        yield (name if count == 0 else f"{name}[{count + 1}]"), index, label


class RequirementFailed(Exception):
    """An unmet requirement (shown as one line)."""


class RequirementItem(pytest.Item):
    """One requirement instance of a spec file."""

    def __init__(self, *, index: int, label: str, mode: str, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.index = index
        self.label = label
        self.mode = mode

    def runtest(self) -> None:
        outcome = _cached(self.config, self.path, self.mode)
        if outcome is None:
            pytest.skip(
                f"{self.path.name} stores no controller (add loop gains or check.result, "
                "or use --pidsynth-mode synthesize)"
            )
        results = outcome.verdict.requirements
        if len(results) <= self.index:
            raise RequirementFailed(
                f"the verifier returned {len(results)} results, expected more than "
                f"{self.index}; the spec changed during the session?"
            )
        finding = finding_of(results[self.index], self.label, outcome.problem, worst_model(outcome, self.index))
        checked = [finding]
        nonlinear = nonlinear_finding(outcome, self.index, self.label)
        if nonlinear is not None:
            checked.append(nonlinear)
        failed = [describe_finding(f) for f in checked if not f.met]
        if failed and finding.hard:
            raise RequirementFailed("\n".join(failed))
        if failed:
            pytest.xfail(f"soft requirement not met: {'; '.join(failed)}")
        unit = f" {finding.unit}" if finding.unit else ""
        margin = f"margin {finding.margin:.4g}{unit}"
        if nonlinear is not None:
            margin += f", nonlinear {nonlinear.margin:.4g}{unit}"
        self.user_properties.append(("pidsynth_margin", margin))
        self.user_properties.append(("pidsynth", "; ".join(describe_finding(f) for f in checked)))

    def repr_failure(
        self, excinfo: pytest.ExceptionInfo[BaseException], style: TracebackStyle | None = None
    ) -> str | TerminalRepr:
        if isinstance(excinfo.value, RequirementFailed):
            return str(excinfo.value)
        if isinstance(excinfo.value, SpecError):
            return excinfo.value.one_line()
        return super().repr_failure(excinfo)

    def reportinfo(self) -> tuple[Path, int | None, str]:
        return self.path, None, self.name


def pytest_report_teststatus(
    report: pytest.TestReport, config: pytest.Config
) -> tuple[str, str, tuple[str, dict[str, bool]]] | None:
    if report.when != "call" or not report.passed:
        return None
    margin = dict(report.user_properties).get("pidsynth_margin")
    if margin is None:
        return None
    return "passed", ".", (f"PASSED ({margin})", {"green": True})
