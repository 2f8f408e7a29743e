"""The exception hierarchy promised to users."""

import pytest

import lanempc


def test_lanempc_error_is_a_value_error() -> None:
    assert issubclass(lanempc.LanempcError, ValueError)
    assert lanempc.LanempcError.__module__ == "lanempc._lanempc"


def test_solver_error_is_a_runtime_error_and_a_lanempc_error() -> None:
    assert issubclass(lanempc.SolverError, RuntimeError)
    assert issubclass(lanempc.SolverError, lanempc.LanempcError)
    with pytest.raises(RuntimeError, match="boom"):
        raise lanempc.SolverError("boom")


def test_submodules_are_importable() -> None:
    for name in ("vehicle", "mpc", "lane", "testbed"):
        mod = getattr(lanempc, name)
        assert mod.__name__ == f"lanempc.{name}"
        for public in mod.__all__:
            assert hasattr(mod, public), f"lanempc.{name}.{public}"
