"""progetto_esame.common.blas: OpenBLAS's thread pool set at run time."""
import pytest

from progetto_esame.common.blas import blas_threads, limit_blas_threads


def test_limit_blas_threads_sets_and_restores_openblas():
    before = blas_threads()
    if before is None:
        pytest.skip('numpy here does not use OpenBLAS')
    try:
        assert limit_blas_threads(1) == before
        assert blas_threads() == 1
    finally:
        limit_blas_threads(before)
    assert blas_threads() == before


def test_limit_blas_threads_refuses_no_threads():
    with pytest.raises(ValueError):
        limit_blas_threads(0)
