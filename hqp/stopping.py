"""Stopping a command by a signal: Ctrl-C (SIGINT), SIGTERM and SIGHUP end it the same way, at any moment.

A stop interrupts at once (:func:`immediate`), in a step's computation too, except inside
a critical section — a step's row going into the trace and its file, a summary being
written (:meth:`Deferred.critical`) — which it waits for, so that the trace and the file
end on a whole step; a second signal stops at once. Either way the command says where it
stopped and exits with ``128 + signal number`` (130 for Ctrl-C), the shells' convention.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import AbstractContextManager, contextmanager

#: the signals that stop a command like Ctrl-C (SIGHUP: the terminal closed; absent on Windows)
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


class Stopped(KeyboardInterrupt):
    """A stop signal arrived; ``signum`` says which (a :class:`KeyboardInterrupt`, so ``except`` of those sees it)."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    @property
    def reason(self) -> str:
        """What ``summary.json`` says in ``stopped``: ``"interrupted"``, or ``"interrupted (SIGTERM)"``."""
        return "interrupted" if self.signum == signal.SIGINT else f"interrupted ({signal.Signals(self.signum).name})"


def stopped_by(exc: BaseException) -> Stopped:
    """``exc`` as a :class:`Stopped` (a plain :class:`KeyboardInterrupt` is Ctrl-C); the stop is then caught.

    Every command that catches a stop calls it: the stop is then no longer remembered as
    swallowed, and :func:`check` does not raise it again.
    """
    _UNCAUGHT.clear()
    return exc if isinstance(exc, Stopped) else Stopped(signal.SIGINT)


def stop_behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The stop ``exc`` was raised from, or ``None`` (a stop inside a native module's import becomes an ImportError).

    pybind11's module initialisation (scipy's HiGHS wrapper, imported the first time a run
    needs it) catches whatever its import raised and raises ``ImportError("initialization
    failed")`` from it: a signal that lands there is still a stop.
    """
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def _raise(signum: int, frame: object) -> None:
    _UNCAUGHT[:] = [signum]
    raise Stopped(signum)


def check() -> None:
    """Raise :class:`Stopped` again if one raised at once was swallowed (no command has caught it yet)."""
    if _UNCAUGHT:
        raise Stopped(_UNCAUGHT.pop())


@contextmanager
def _handlers(handler) -> Iterator[None]:
    """``handler`` for every stop signal while inside (main thread only: elsewhere signals are not ours)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, handler) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@contextmanager
def immediate() -> Iterator[None]:
    """Inside, a stop signal raises :class:`Stopped` where the program is."""
    with _handlers(_raise):
        yield


class Deferred:
    """Stop signals: at once outside :meth:`critical` sections, at their end inside; a second one stops at once.

    A stop raised at once can land where Python swallows exceptions — a weakref callback,
    an import lock's cleanup, a ``__del__``: it prints "Exception ignored" and goes on. So
    the stop is remembered until a command catches it (:func:`stopped_by`), and the end of
    the next critical section raises it again: the run still ends, on a whole step.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self.depth = 0
        self._section = _Critical(self)

    def __call__(self, signum: int, frame: object) -> None:
        if self.depth == 0 or self.signum is not None:  # outside a critical section, or asked twice: stop now
            _raise(signum, frame)
        self.signum = signum

    def critical(self) -> AbstractContextManager[None]:
        """A section a stop signal waits for (the request is raised when the outermost one ends).

        The same reentrant object every time (a run enters one a step: a generator-made
        context each time cost more than the step's row).
        """
        return self._section

    def check(self) -> None:
        """Raise :class:`Stopped` if a stop signal arrived since the last check (or one raised was swallowed)."""
        if self.signum is not None:
            signum, self.signum = self.signum, None
            _UNCAUGHT.clear()
            raise Stopped(signum)
        check()


class _Critical:
    """:meth:`Deferred.critical`'s section: the depth counted, the request checked when the outermost one ends."""

    __slots__ = ("request",)

    def __init__(self, request: Deferred) -> None:
        self.request = request

    def __enter__(self) -> None:
        self.request.depth += 1

    def __exit__(self, exc_type: object, exc: object, tb: object) -> bool:
        request = self.request
        request.depth -= 1
        if exc_type is None and request.depth == 0:  # an exception goes on as it is (as a finally: would)
            request.check()
        return False


@contextmanager
def deferred() -> Iterator[Deferred]:
    """Inside, a stop signal raises at once except in the request's :meth:`Deferred.critical` sections."""
    request = Deferred()
    with _handlers(request):
        yield request


#: the stop raised at once and not yet caught by a command (:func:`stopped_by`), if any
_UNCAUGHT: list[int] = []
