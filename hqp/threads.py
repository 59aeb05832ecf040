"""BLAS threads during a solve: one by default, where threads cost more than they give.

OpenBLAS starts a thread per core and spins them on every call; the products and
decompositions of a control step are small, so the threads bring nothing on a quiet
machine and, on a loaded one (a robot's computer, a shared CI runner), wait for a core:
a 60-robot team hierarchy took 52 ms with OpenBLAS's two threads under load against
17 ms with one, a 100-robot swap's step 9.4 s against 0.1 s (docs/benchmark.md). So the
engine runs its dense solves of :data:`LIMIT_FROM` inputs or more (the sparse cascade and
the compiled small cascade call no BLAS) with ``blas_threads`` BLAS threads (1 unless told
otherwise), through threadpoolctl's controller of each BLAS library, and gives each its
own count back after; smaller solves are left alone (their calls are single-threaded
anyway, and the limit costs about 9 us).

Choose per solver (``HierarchySolver(..., blas_threads=2)``, the same on a ``Controller``;
``None`` leaves BLAS as it is) or per process (``HQP_BLAS_THREADS=2``, or ``all``).
"""

from __future__ import annotations

import os
import threading
from contextlib import nullcontext
from functools import cache

from .errors import InputError

#: solves with at least this many inputs run under the thread limit
LIMIT_FROM = 16


def default_threads() -> int | None:
    """``HQP_BLAS_THREADS`` (a number, or ``all`` for no limit); 1 when it is not set."""
    value = os.environ.get("HQP_BLAS_THREADS", "1").strip().lower()
    if value in ("all", "none", ""):
        return None
    try:
        threads = int(value)
    except ValueError:
        raise InputError(f"HQP_BLAS_THREADS: expected a number of threads or 'all', found {value!r}") from None
    if threads < 1:
        raise InputError(f"HQP_BLAS_THREADS: expected a number of threads >= 1 or 'all', found {threads}")
    return threads


def checked(threads: object) -> int | None:
    """A ``blas_threads`` argument: an integer >= 1, or ``None`` (no limit)."""
    if threads is None:
        return None
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InputError(f"blas_threads must be an integer >= 1 or None, got {threads!r}")
    return threads


@cache
def _controller():
    """The BLAS libraries loaded, seen by threadpoolctl (made once, after numpy and scipy are)."""
    import scipy.linalg  # noqa: F401  (its own OpenBLAS, loaded so that the controller sees it)
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


_inside = threading.local()  # a limit already set in this thread (a Controller's step around its solve)


@cache
def _blas_libraries() -> tuple:
    """The controller threadpoolctl made of each BLAS library loaded (numpy's and scipy's OpenBLAS: two here)."""
    return tuple(_controller().select(user_api="blas").lib_controllers)


class _Limited:
    """``threads`` BLAS threads inside, each library's own count given back after.

    Each library's ``get_num_threads`` and ``set_num_threads`` (threadpoolctl's
    ``LibController``), not ``ThreadpoolController.limit``: that one re-reads every
    library's full info on entry and exit, 32 us a solve here against about 9 us.
    """

    __slots__ = ("before", "threads")

    def __init__(self, threads: int) -> None:
        self.threads = threads
        self.before: list[int] = []

    def __enter__(self) -> None:
        libraries = _blas_libraries()
        self.before = [lib.get_num_threads() for lib in libraries]
        try:
            for lib, count in zip(libraries, self.before):
                if count is not None and count != self.threads:  # None: a library that cannot say (left alone)
                    lib.set_num_threads(self.threads)
        except BaseException:  # a stop signal in the middle: the counts set so far given back
            self._restore()
            raise
        _inside.on = True

    def __exit__(self, *exc: object) -> None:
        _inside.on = False
        self._restore()

    def _restore(self) -> None:
        for lib, count in zip(_blas_libraries(), self.before):
            if count is not None and count != self.threads:
                lib.set_num_threads(count)


def prepare(n: int, threads: int | None) -> None:
    """Make now what :func:`limit` makes at its first limited solve of ``n`` inputs: threadpoolctl's view of BLAS.

    15 ms here (threadpoolctl's import and its scan of the loaded libraries): a control loop
    pays it at set-up, not in its first step (:meth:`hqp.HierarchySolver.prepare`).
    """
    if threads is not None and n >= LIMIT_FROM:
        _blas_libraries()


def limit(n: int, threads: int | None):
    """The context a solve of ``n`` inputs runs in: ``threads`` BLAS threads from :data:`LIMIT_FROM` on."""
    if threads is None or n < LIMIT_FROM or getattr(_inside, "on", False):
        return nullcontext()
    return _Limited(threads)
