"""The root locus of one loop of a coupled design (pidsynth.reports.locus) against the closed loop by hand."""

from __future__ import annotations

import numpy as np
import pytest

from pidsynth.pipeline import problem_from_spec
from pidsynth.reports.locus import loop_locus
from pidsynth.spec import parse_spec
from pidsynth.verification.simulate import closed_loop_poles

# G(s) = [[2/(s+1), 0.25/(s+0.5)], [0.1/(s+0.25), 2/(s+2)]] with PI loops on the diagonal
SPEC = """
schema: 1
name: locus
plant:
  state_space:
    A: [[-1, 0, 0, 0], [0, -0.5, 0, 0], [0, 0, -0.25, 0], [0, 0, 0, -2]]
    B: [[1, 0], [0, 1], [1, 0], [0, 1]]
    C: [[2, 0.25, 0, 0], [0, 0, 0.1, 2]]
controller:
  loops:
    - {output: 0, input: 0, structure: pi, gains: {kp: 1, ki: 1}}
    - {output: 1, input: 1, structure: pi, gains: {kp: 0.5, ki: 1}}
horizon: 20 s
{sample}
outputs: {export: []}
"""
FACTORS = np.array([0.1, 1.0, 3.0, 10.0])


def reference_poles(k: float, loop: int) -> np.ndarray:
    """The closed loop by hand: x' = A x + B u, u = Kp e + Ki xi, xi' = e, e = -y = -C x."""
    a = np.diag([-1.0, -0.5, -0.25, -2.0])
    b = np.array([[1.0, 0], [0, 1], [1, 0], [0, 1]])
    c = np.array([[2.0, 0.25, 0, 0], [0, 0, 0.1, 2]])
    kp, ki = np.array([1.0, 0.5]), np.array([1.0, 1.0])
    kp[loop] *= k
    ki[loop] *= k
    closed = np.block([[a - b @ np.diag(kp) @ c, b @ np.diag(ki)], [-c, np.zeros((2, 2))]])
    return np.linalg.eigvals(closed)


@pytest.mark.parametrize("loop", [0, 1])
def test_continuous_locus_against_python_control(loop: int) -> None:
    problem = problem_from_spec(parse_spec(SPEC.replace("{sample}", ""), source="locus.yaml"))
    branches = loop_locus(problem, tuple(problem.start_gains), loop, FACTORS)
    assert branches is not None and branches.shape == (FACTORS.size, 6)
    for k, poles in zip(FACTORS, branches):
        np.testing.assert_allclose(np.sort_complex(poles), np.sort_complex(reference_poles(k, loop)), atol=1e-8)


def test_sampled_locus_at_one_is_the_design() -> None:
    problem = problem_from_spec(parse_spec(SPEC.replace("{sample}", "sample_time: 0.1 s"), source="locus.yaml"))
    branches = loop_locus(problem, tuple(problem.start_gains), 1, FACTORS)
    assert branches is not None
    design, dt = closed_loop_poles(problem, list(problem.start_gains))
    assert dt == pytest.approx(0.1)
    np.testing.assert_allclose(np.sort_complex(branches[1]), np.sort_complex(design), atol=1e-10)
    assert np.max(np.abs(branches[0])) < 1.0  # a tenth of the gain: stable
