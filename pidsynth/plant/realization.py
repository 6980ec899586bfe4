"""State-space building blocks on plain arrays: realizations, Padé, series and structure.

These work on matrices only, so :mod:`pidsynth.plant.lti` and other plant
modules share them without importing each other.
"""

from __future__ import annotations

import math

import numpy as np
import scipy

__all__ = [
    "block_diagonal",
    "delay_free_step",
    "pade_state_space",
    "series_connection",
    "states_reached_from",
    "states_seen_by",
    "tf_to_state_space",
]


def states_reached_from(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """States a signal entering through ``b`` can move (structurally: by A's sparsity)."""
    graph = A != 0
    reached = b != 0
    frontier = reached.copy()
    while np.any(frontier):
        new = np.any(graph[:, frontier], axis=1) & ~reached
        reached |= new
        frontier = new
    return reached


def states_seen_by(A: np.ndarray, c: np.ndarray) -> np.ndarray:
    """States that move the output row ``c`` (structurally)."""
    return states_reached_from(A.T, c)


def tf_to_state_space(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, ...]:
    """Controllable canonical form of a proper SISO transfer function (den monic)."""
    n = den.size - 1
    num_full = np.concatenate([np.zeros(den.size - num.size), num])
    d = num_full[0]
    if n == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.array([[d]])
    A = np.zeros((n, n))
    A[0, :] = -den[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = (num_full[1:] - d * den[1:]).reshape(1, n)
    return A, B, C, np.array([[d]])


def delay_free_step(A: np.ndarray, b: np.ndarray, c: np.ndarray, d: float, t: np.ndarray) -> np.ndarray:
    """Exact step response ``c x(t) + d`` of ``x' = A x + b`` on the grid ``t`` (t >= 0, increasing)."""
    n = A.shape[0]
    if n == 0:
        return np.full(t.shape, d)
    # x(t) = integral_0^t exp(A s) ds b, from the augmented exponential (exact for any A).
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A
    M[:n, n] = b
    values = np.empty(t.shape)
    diffs = np.diff(np.concatenate([[0.0], t]))
    z = np.zeros(n + 1)
    z[n] = 1.0
    spacing = (t[-1] - t[0]) / (t.size - 1) if t.size > 64 else 0.0
    if spacing > 0 and np.all(np.abs(t - (t[0] + spacing * np.arange(t.size))) <= 1e-9 * spacing):
        # a uniform grid (the usual case): the states in blocks of columns, E^k z for k < B by steps and
        # then whole blocks at once by E^B, about 2 sqrt(N) matrix products instead of N Python steps
        E = scipy.linalg.expm(M * spacing)
        first = scipy.linalg.expm(M * diffs[0]) @ z
        count = t.size
        width = math.isqrt(count - 1) + 1
        block = np.empty((n + 1, width))
        block[:, 0] = first
        for k in range(1, width):
            block[:, k] = E @ block[:, k - 1]
        jump = np.linalg.matrix_power(E, width)
        states = np.empty((n + 1, count))
        for start in range(0, count, width):
            stop = min(start + width, count)
            states[:, start:stop] = block[:, : stop - start]
            block = jump @ block
        return c @ states[:n] + d
    # a non-uniform grid: step along it, reusing exp(M*dt) for repeated spacings
    cache: dict[float, np.ndarray] = {}
    for k, h in enumerate(diffs):
        key = round(h, 15)
        E = cache.get(key)
        if E is None:
            E = scipy.linalg.expm(M * h)
            cache[key] = E
        z = E @ z
        values[k] = c @ z[:n] + d
    return values


def pade_state_space(delay: float, order: int) -> tuple[np.ndarray, ...]:
    """Balanced state-space realisation of the [order/order] Padé approximant of exp(-delay*s)."""
    if delay == 0:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    n = order
    # exp(-x) ~ q(-x)/q(x), q(x) = sum_k c_k x^k, c_k = (2n-k)! n! / ((2n)! k! (n-k)!)
    f = math.factorial
    c = np.array([f(2 * n - k) * f(n) / (f(2 * n) * f(k) * f(n - k)) for k in range(n + 1)])
    den = c[::-1] / c[n]
    num = (c * (-1.0) ** np.arange(n + 1))[::-1] / c[n]
    A, B, C, D = tf_to_state_space(num, den)
    A, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    B, C = B / scale[:, None], C * scale[None, :]
    # x = L s: (L s I - A)^-1 = (s I - A/L)^-1 / L
    return A / delay, B / delay, C, D


def block_diagonal(blocks: list[tuple[np.ndarray, ...]]) -> tuple[np.ndarray, ...]:
    return tuple(scipy.linalg.block_diag(*(block[i] for block in blocks)) for i in range(4))


def series_connection(first: tuple[np.ndarray, ...], second: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """``u -> first -> second -> y`` with the states of ``first`` before those of ``second``."""
    A1, B1, C1, D1 = first
    A2, B2, C2, D2 = second
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.zeros((n1 + n2, n1 + n2))
    A[:n1, :n1] = A1
    A[n1:, :n1] = B2 @ C1
    A[n1:, n1:] = A2
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return A, B, C, D2 @ D1
