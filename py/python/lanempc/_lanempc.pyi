"""Type stub for the compiled module ``lanempc._lanempc``."""

__version__: str
