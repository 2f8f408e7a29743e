"""lanempc.lane (see the package docstring; filled in by the lane bindings)."""

__all__: list[str] = []
