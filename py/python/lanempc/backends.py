"""Where the runs of a study execute: this process, or a Ray cluster.

A *backend* maps a picklable function over a list of picklable work items and
returns the results in the order of the items. :func:`lanempc.testbed.sweep`
(and the generated-road bench) take one as ``backend=``:

- ``None`` / ``"local"``: the compiled code's own loop in this process
  (rayon where the Rust side parallelises);
- ``"ray"``: :class:`RayBackend` with its defaults (joins a running Ray, or
  starts a local one with :func:`ray.init`);
- a :class:`RayBackend`, or any object with a ``map(fn, items, progress)``
  method of the same meaning (a :class:`LocalBackend`, a Dask or
  ``concurrent.futures`` adapter of your own).

Every run of lanempc is deterministic given its seed and releases the GIL
inside the compiled code, so a run's result does not depend on where it ran:
a sweep on Ray equals the local one (wall-clock timings excepted).

Ray is an optional dependency: ``pip install 'lanempc[ray]'``. To use a
cluster, connect first and pass the backend::

    import ray
    ray.init(address="ray://head-node:10001")  # or "auto" on a cluster node
    testbed.sweep("curve", speeds, backend="ray")
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol, TypeVar

T = TypeVar("T")
R = TypeVar("R")

Progress = Callable[[int, int], object]

__all__ = ["Backend", "LocalBackend", "RayBackend", "resolve"]


class Backend(Protocol):
    """What a backend provides: an ordered, possibly distributed, map."""

    def map(
        self, fn: Callable[[T], R], items: Sequence[T], progress: Progress | None = None
    ) -> list[R]:
        """``[fn(x) for x in items]``, in order; ``progress(done, total)`` after each."""
        ...


class LocalBackend:
    """Runs every item in this process, one after the other."""

    def map(
        self, fn: Callable[[T], R], items: Sequence[T], progress: Progress | None = None
    ) -> list[R]:
        out = []
        for i, x in enumerate(items):
            out.append(fn(x))
            if progress is not None:
                progress(i + 1, len(items))
        return out

    def __repr__(self) -> str:
        return "LocalBackend()"


class RayBackend:
    """Runs each item as one Ray task (``ray.remote(fn)``).

    ``address``: passed to :func:`ray.init` when Ray is not initialised yet
    (``None`` starts a local Ray on this machine, ``"auto"`` joins the cluster
    this node belongs to, ``"ray://host:10001"`` a remote one through Ray
    Client); when Ray is already initialised it is used as it is. ``init``:
    further :func:`ray.init` keyword arguments (e.g. ``num_cpus=2``).
    ``num_cpus``: CPUs reserved per task (default 1: one run per core; the
    runs are single-threaded). ``max_retries``: Ray's retries of a task
    whose worker died (default 0: a failure is reported, never hidden).

    Items and results travel through Ray's object store, so they must be
    picklable (:class:`lanempc.testbed.Scenario` and
    :class:`lanempc.testbed.SimConfig` are).
    """

    def __init__(
        self,
        address: str | None = None,
        *,
        num_cpus: float = 1.0,
        max_retries: int = 0,
        init: dict[str, Any] | None = None,
    ) -> None:
        if not num_cpus > 0:
            from lanempc import LanempcError

            raise LanempcError(f"num_cpus must be > 0, got {num_cpus}")
        self.address = address
        self.num_cpus = float(num_cpus)
        self.max_retries = int(max_retries)
        self.init = dict(init or {})

    def _ray(self) -> Any:
        try:
            import ray
        except ImportError as e:  # pragma: no cover - depends on the install
            raise ImportError(
                "the Ray backend needs Ray: pip install 'lanempc[ray]'"
            ) from e
        if not ray.is_initialized():
            ray.init(address=self.address, **self.init)
        return ray

    def map(
        self, fn: Callable[[T], R], items: Sequence[T], progress: Progress | None = None
    ) -> list[R]:
        ray = self._ray()
        task = ray.remote(num_cpus=self.num_cpus, max_retries=self.max_retries)(fn)
        refs = [task.remote(x) for x in items]
        index = {r: i for i, r in enumerate(refs)}
        out: list[Any] = [None] * len(refs)
        pending = list(refs)
        done = 0
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for r in ready:
                    out[index[r]] = ray.get(r)
                    done += 1
                    if progress is not None:
                        progress(done, len(refs))
        except BaseException:
            for r in pending:
                ray.cancel(r)
            raise
        return out

    def __repr__(self) -> str:
        return f"RayBackend(address={self.address!r}, num_cpus={self.num_cpus})"


def resolve(backend: object) -> Backend | None:
    """The backend an argument names: ``None`` for the built-in local loop."""
    if backend is None or backend == "local":
        return None
    if backend == "ray":
        return RayBackend()
    if callable(getattr(backend, "map", None)):
        return backend  # type: ignore[return-value]
    from lanempc import LanempcError

    raise LanempcError(
        f"backend must be None, 'local', 'ray' or an object with a map(fn, items, "
        f"progress) method, got {backend!r}"
    )
