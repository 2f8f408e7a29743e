"""lanempc: lane-keeping research testbed (bicycle models, LTV-MPC, lane detection).

The compiled core lives in the private module ``lanempc._lanempc``; this package
re-exports its public API.
"""

from lanempc._lanempc import __version__

__all__ = ["__version__"]
