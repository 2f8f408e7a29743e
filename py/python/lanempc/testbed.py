"""lanempc.testbed (see the package docstring; filled in by the testbed bindings)."""

__all__: list[str] = []
