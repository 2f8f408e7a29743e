"""Type stub for the compiled module ``lanempc._lanempc``.

Checked against the compiled module by ``make test`` (``mypy.stubtest``).
Each area keeps its declarations between its own markers.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

class LanempcError(ValueError):
    """Bad input (shape, dtype, range, configuration); base of every lanempc error."""

class SolverError(LanempcError, RuntimeError):
    """A solver or simulation failed on valid input."""

# ---- vehicle: begin ----------------------------------------------------------


# ---- vehicle: end ------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- mpc: begin --------------------------------------------------------------


# ---- mpc: end ----------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- lane: begin -------------------------------------------------------------


# ---- lane: end ---------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- camera: begin -----------------------------------------------------------


# ---- camera: end -------------------------------------------------------------

# (spacer: keep the sections apart so that parallel edits merge cleanly)

# ---- testbed: begin ----------------------------------------------------------


# ---- testbed: end ------------------------------------------------------------
