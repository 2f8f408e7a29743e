"""lanempc.mpc (see the package docstring; filled in by the mpc bindings)."""

__all__: list[str] = []
