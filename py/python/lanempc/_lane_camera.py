"""Camera model, calibration and synthetic camera (re-exported by :mod:`lanempc.lane`)."""

__all__: list[str] = []
