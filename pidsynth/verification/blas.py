"""One BLAS thread for numpy's and scipy's matrix products while pidsynth verifies and synthesizes.

Every matrix pidsynth multiplies is small: a plant of tens of states, a few
hundred with long dead times held as shift registers. On such products the
threads of OpenBLAS only hand work to each other, and where the other cores
are busy (the workers of a sweep, a test run, any other job) each product
that wakes a sleeping BLAS thread waits for the scheduler: on the FOPDT sweep
example a point took 0.33 s with the default two threads and 0.19 s with one,
on a 2-core machine with one other job running.

The limit is process-wide (``threadpoolctl``), so it is set only while the
work runs and put back afterwards; nested and concurrent uses share one count
(the first to enter sets it, the last to leave restores it), and a nested use
costs a lock. CasADi's own copy of OpenBLAS, which IPOPT's linear solver uses,
is limited separately while a solve runs (:mod:`pidsynth.synthesis.nlp.blas`).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import threadpoolctl

__all__ = ["single_blas_thread"]

_LOCK = threading.Lock()
_state: dict[str, Any] = {"depth": 0, "limiter": None, "controller": None}


def _controller() -> threadpoolctl.ThreadpoolController:
    """The BLAS libraries of this process, found once (the search costs about 5 ms)."""
    if _state["controller"] is None:
        # scipy.linalg (expm, hessenberg, ...) links its own copy of OpenBLAS, loaded with the module:
        # it must be loaded before the search to be found (the verifier uses it right after anyway)
        import scipy.linalg  # noqa: F401

        _state["controller"] = threadpoolctl.ThreadpoolController()
    return _state["controller"]


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the body with numpy's and scipy's BLAS limited to one thread."""
    with _LOCK:
        if _state["depth"] == 0:
            _state["limiter"] = _controller().limit(limits=1, user_api="blas")
        _state["depth"] += 1
    try:
        yield
    finally:
        with _LOCK:
            _state["depth"] -= 1
            if _state["depth"] == 0:
                _state["limiter"].restore_original_limits()
                _state["limiter"] = None
