"""One BLAS thread while IPOPT solves: the count is set and put back."""

from __future__ import annotations

import ctypes
import os
import sys

import pytest

from pidsynth.synthesis.blas import casadi_openblas, single_blas_thread


class FakeOpenBLAS:
    def __init__(self, threads: int) -> None:
        self.threads = threads
        self.calls: list[int] = []

    def openblas_get_num_threads(self) -> int:
        return self.threads

    def openblas_set_num_threads(self, n: int) -> None:
        self.calls.append(n)
        self.threads = n


@pytest.mark.parametrize("before", [1, 2, 8])
def test_single_thread_inside_and_restored_after(before):
    lib = FakeOpenBLAS(before)
    with single_blas_thread(lib):
        assert lib.threads == 1
    assert lib.threads == before


def test_nested_solves_restore_once_at_the_outer_exit():
    lib = FakeOpenBLAS(4)
    with single_blas_thread(lib):
        with single_blas_thread(lib):
            assert lib.threads == 1
        assert lib.threads == 1  # the outer solve still runs
    assert lib.threads == 4
    assert lib.calls == [1, 4]


def test_restored_when_the_solve_raises():
    lib = FakeOpenBLAS(3)
    with pytest.raises(RuntimeError, match="solver failed"), single_blas_thread(lib):
        raise RuntimeError("solver failed")
    assert lib.threads == 3


def test_without_a_library_the_context_does_nothing(monkeypatch):
    from pidsynth.synthesis import blas

    monkeypatch.setattr(blas, "casadi_openblas", lambda: None)
    with single_blas_thread():
        pass  # no library to control, and no error


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RTLD_NOLOAD and sonames: checked on Linux")
def test_the_controlled_library_is_the_one_mumps_loaded():
    import casadi as ca

    x = ca.SX.sym("x")
    ca.nlpsol("s", "ipopt", {"x": x, "f": x**2}, {"ipopt": {"sb": "yes", "print_level": 0}, "print_time": False})
    lib = casadi_openblas()
    if lib is None:
        pytest.skip("this CasADi build has no bundled OpenBLAS")
    # the copy MUMPS links against, by its soname, among the loaded libraries
    soname = "libcasadi-tp-openblas.so.0"
    loaded = ctypes.CDLL(os.path.join(os.path.dirname(ca.__file__), soname), mode=os.RTLD_NOLOAD)
    assert lib._handle == loaded._handle
    before = lib.openblas_get_num_threads()
    with single_blas_thread():
        assert loaded.openblas_get_num_threads() == 1
    assert loaded.openblas_get_num_threads() == before
