"""The Python export: imported from the generated file and compared with the reference bit for bit."""

from __future__ import annotations

import ast
import importlib.util

import numpy as np
import pytest
from export_cases import all_loops

from pidsynth.export import render_python, simulate_controller, standard_excitation

LOOPS = all_loops()
EXC = standard_excitation(300, scale=1.0)


@pytest.fixture(scope="module")
def module(tmp_path_factory):
    path = tmp_path_factory.mktemp("py") / "controllers_under_test.py"
    path.write_text(render_python([lp for _, lp in LOOPS]), encoding="utf-8")
    spec = importlib.util.spec_from_file_location("controllers_under_test", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("case_id, loop", LOOPS, ids=[c for c, _ in LOOPS])
def test_python_class_equals_reference(module, case_id, loop):
    ctrl = getattr(module, f"Controller_{loop.name}")()
    out = []
    for k in range(EXC.n):
        if EXC.reset[k]:
            ctrl.reset()
        out.append(ctrl.step(EXC.r[k], EXC.y[k], bool(EXC.manual[k]), float(EXC.u_manual[k])))
    ref = simulate_controller(loop, EXC.r, EXC.y, manual=EXC.manual, u_manual=EXC.u_manual, reset=EXC.reset)
    np.testing.assert_array_equal(np.array(out), ref)


def test_only_the_standard_library():
    tree = ast.parse(render_python([lp for _, lp in LOOPS]))
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert imported == {"math"}


def test_controllers_listed(module):
    assert tuple(f"Controller_{lp.name}" for _, lp in LOOPS) == module.CONTROLLERS
