"""One numpy/scipy BLAS thread while a spec runs or a design is verified: set, shared when nested, put back."""

from __future__ import annotations

import scipy.linalg  # noqa: F401  (its own OpenBLAS must be among the libraries checked)
import threadpoolctl

from pidsynth.verification.blas import single_blas_thread


def _blas_threads() -> dict[str, int]:
    infos = threadpoolctl.threadpool_info()
    return {info["filepath"]: info["num_threads"] for info in infos if info["user_api"] == "blas"}


def test_every_blas_library_has_one_thread_inside_and_its_own_count_after():
    before = _blas_threads()
    assert before, "no BLAS library found"
    with single_blas_thread():
        inside = _blas_threads()
        with single_blas_thread():
            nested = _blas_threads()
        after_nested = _blas_threads()
    after = _blas_threads()
    assert set(inside) >= set(before)
    assert all(n == 1 for n in inside.values())
    assert nested == inside and after_nested == inside  # the inner exit does not restore
    assert after == {path: before.get(path, after[path]) for path in after}


def test_the_count_is_put_back_when_the_body_raises():
    before = _blas_threads()
    try:
        with single_blas_thread():
            raise RuntimeError("a failed verification")
    except RuntimeError:
        pass
    assert _blas_threads() == before
