"""One BLAS thread for IPOPT's linear algebra while an NLP solves.

IPOPT's MUMPS factors and solves the KKT system of the synthesis NLP: about
two thousand tiny fronts per factorization, each a handful of BLAS calls on
blocks of a few rows. CasADi ships its own OpenBLAS for MUMPS, and by default
it runs one thread per core. On blocks that small the threads only hand work
to each other: on the stage, the solve took 4-7 % less wall time with one BLAS
thread (2-core machine), on the very same iterations.

The setting is process-wide, so it is changed only while a solve runs and put
back afterwards (nested and concurrent solves share one count). Where the
library or its symbols are not found (another CasADi build, another BLAS, a
platform without ``RTLD_NOLOAD``), the context does nothing.
"""

from __future__ import annotations

import ctypes
import glob
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_LOCK = threading.Lock()
_depth: dict[int, list[int]] = {}  # library handle -> [solves running, thread count before the first]
_found: list[Any] = []  # the loaded library, once found


def casadi_openblas() -> Any | None:
    """CasADi's bundled OpenBLAS as loaded in this process, if there is one to control.

    Returns
    -------
    ctypes.CDLL or None
        The library MUMPS uses; None where it is not loaded (yet), has no
        thread-count functions, or cannot be told apart from other copies.

    Notes
    -----
    A wheel holds several copies of the library (one per file name), and
    only the one MUMPS loaded counts: the files are opened with
    ``RTLD_NOLOAD``, which finds a library only if it is loaded already.
    Where the platform has no ``RTLD_NOLOAD`` (Windows), nothing is
    controlled. CasADi loads the library with its IPOPT plugin, so before the
    first solver is built there is nothing to find yet.
    """
    with _LOCK:
        if _found:
            return _found[0]
        mode = getattr(os, "RTLD_NOLOAD", None)
        if mode is None:
            return None
        try:
            import casadi
        except ImportError:
            return None
        folder = os.path.dirname(casadi.__file__)
        for pattern in ("libcasadi-tp-openblas*.so*", "libcasadi-tp-openblas*.dylib"):
            for path in sorted(glob.glob(os.path.join(folder, pattern))):
                try:
                    lib = ctypes.CDLL(path, mode=mode | ctypes.RTLD_LOCAL)
                except OSError:
                    continue  # not the loaded copy
                if hasattr(lib, "openblas_set_num_threads") and hasattr(lib, "openblas_get_num_threads"):
                    lib.openblas_get_num_threads.restype = ctypes.c_int
                    lib.openblas_set_num_threads.argtypes = [ctypes.c_int]
                    _found.append(lib)
                    return lib
        return None


@contextmanager
def single_blas_thread(lib: Any | None = None) -> Iterator[None]:
    """Run the body with CasADi's OpenBLAS on one thread, then restore its count.

    Parameters
    ----------
    lib
        The library to control (default: :func:`casadi_openblas`). Any object
        with ``openblas_get_num_threads()`` and ``openblas_set_num_threads(n)``.
    """
    lib = casadi_openblas() if lib is None else lib
    if lib is None:
        yield
        return
    key = getattr(lib, "_handle", None) or id(lib)  # (two CDLL objects of one library share a handle)
    with _LOCK:
        if key not in _depth:
            _depth[key] = [0, int(lib.openblas_get_num_threads())]
            lib.openblas_set_num_threads(1)
        _depth[key][0] += 1
    try:
        yield
    finally:
        with _LOCK:
            _depth[key][0] -= 1
            if _depth[key][0] == 0:
                lib.openblas_set_num_threads(_depth.pop(key)[1])
