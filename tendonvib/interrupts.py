"""Ctrl-C taken where it is safe.

Python raises KeyboardInterrupt wherever the main thread happens to be when SIGINT arrives.
Inside some libraries it is lost or changed on the way: raised in a finalizer or a weakref
callback (fmpy leaves an open zip member to the garbage collector) it is printed and dropped;
inside CasADi's ``nlpsol`` it comes out as a ``SystemError``, or IPOPT's callback warns and
carries on. Code that runs such libraries takes Ctrl-C with :func:`deferred`: the signal is
noted, and raised as a KeyboardInterrupt at the next :func:`check` and when the block ends; a
second Ctrl-C raises at once. Only the main thread takes signals: in another thread, or where
SIGINT is ignored (a sweep's worker process), nothing changes.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["check", "deferred", "from_interrupt", "in_main_thread"]

_pending: list[int] = []  # the Ctrl-C noted and not yet raised


def in_main_thread() -> bool:
    """Whether this is the main thread, the only one Python delivers signals to."""
    return threading.current_thread() is threading.main_thread()


def check() -> None:
    """Raise the KeyboardInterrupt of a Ctrl-C that :func:`deferred` noted."""
    if _pending:
        _pending.clear()
        raise KeyboardInterrupt


def from_interrupt(exc: BaseException | None) -> bool:
    """Whether ``exc`` is, or was raised while handling or because of, a KeyboardInterrupt.

    Parameters
    ----------
    exc : BaseException or None
        The exception; its ``__cause__`` and ``__context__`` chain is followed.

    Returns
    -------
    bool
        True if a KeyboardInterrupt is in the chain.

    Examples
    --------
    >>> try:
    ...     try:
    ...         raise KeyboardInterrupt
    ...     except KeyboardInterrupt:
    ...         raise SystemError("nlpsol failed")
    ... except SystemError as exc:
    ...     from_interrupt(exc)
    True
    >>> from_interrupt(ValueError())
    False
    """
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


@contextlib.contextmanager
def deferred(*, drop: bool = False) -> Iterator[None]:
    """Note Ctrl-C during the block instead of raising it there (see the module docstring).

    An exception that an interrupt caused (CasADi's ``SystemError``), or any exception while a
    Ctrl-C is pending, becomes a KeyboardInterrupt.

    Parameters
    ----------
    drop : bool, optional
        A Ctrl-C during the block is dropped, even a second one (for the last renames that
        publish a complete output).

    Raises
    ------
    KeyboardInterrupt
        At the block's end for a Ctrl-C noted during it (unless ``drop``), or in place of an
        exception an interrupt caused.
    """
    previous = signal.getsignal(signal.SIGINT)
    if not callable(previous) or not in_main_thread():
        yield
        return

    def handler(signum, frame):
        if _pending and not drop:
            raise KeyboardInterrupt
        _pending.append(signum)

    signal.signal(signal.SIGINT, handler)
    try:
        yield
    except Exception as exc:
        if _pending or from_interrupt(exc):
            _pending.clear()
            raise KeyboardInterrupt from exc
        raise
    finally:
        signal.signal(signal.SIGINT, previous)
    if drop:
        _pending.clear()
    else:
        check()
