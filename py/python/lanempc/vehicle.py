"""lanempc.vehicle (see the package docstring; filled in by the vehicle bindings)."""

__all__: list[str] = []
