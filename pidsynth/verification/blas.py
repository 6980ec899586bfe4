"""One BLAS thread for numpy's matrix products while pidsynth verifies and synthesizes.

Every matrix pidsynth multiplies is small: a plant of tens of states, a few
hundred with long dead times held as shift registers. On such products the
threads of numpy's OpenBLAS only hand work to each other, and where the other
cores are busy (the workers of a sweep, a test run, any other job) each
product that wakes a sleeping BLAS thread waits for the scheduler: on the
FOPDT sweep example a point took 0.33 s with the default two threads and
0.19 s with one, on a 2-core machine with one other job running.

The limit is process-wide (``threadpoolctl``), so it is set only while the
work runs and put back afterwards; nested uses are cheap (about 10 us).
CasADi's own copy of OpenBLAS, which IPOPT's linear solver uses, is limited
separately while a solve runs (:mod:`pidsynth.synthesis.nlp.blas`).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import threadpoolctl

__all__ = ["single_blas_thread"]

_controllers: list[threadpoolctl.ThreadpoolController] = []  # found once: the search costs ~5 ms


@contextmanager
def single_blas_thread() -> Iterator[None]:
    """Run the body with numpy's (and scipy's) BLAS limited to one thread."""
    if not _controllers:
        _controllers.append(threadpoolctl.ThreadpoolController())
    with _controllers[0].limit(limits=1, user_api="blas"):
        yield
