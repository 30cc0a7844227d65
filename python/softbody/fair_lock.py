"""A reentrant lock that a waiting thread gets before the thread that just released it.

``threading.RLock`` lets a thread that releases and at once re-acquires (a loop of
``step()`` calls) win again and again, so a reader on another thread (``positions``)
could wait behind hundreds of calls. Here every acquirer first passes a turnstile that a
waiting thread holds while it waits: the releaser, coming back, queues behind the waiter,
so a reader waits for the call running now, not for every later one.
"""

from __future__ import annotations

import threading

from .errors import StateError

_get_ident = threading.get_ident


class FairLock:
    """A reentrant lock; Ctrl-C while waiting for it raises KeyboardInterrupt, holding
    nothing. Costs about 2 µs a call more than an RLock when nobody waits."""

    __slots__ = ("_turnstile", "_mutex", "_owner", "_depth")

    def __init__(self) -> None:
        self._turnstile = threading.Lock()
        self._mutex = threading.Lock()
        self._owner: int | None = None  # only the owner sets or clears it
        self._depth = 0

    def acquire(self) -> bool:
        me = _get_ident()
        if self._owner == me:
            self._depth += 1
            return True
        with self._turnstile:  # held while waiting for the mutex: later comers queue here
            self._mutex.acquire()
        self._owner = me
        self._depth = 1
        return True

    def release(self) -> None:
        if self._owner != _get_ident():
            raise StateError("cannot release a FairLock this thread does not hold")
        self._depth -= 1
        if not self._depth:
            self._owner = None
            self._mutex.release()

    __enter__ = acquire

    def __exit__(self, *exc) -> None:
        self.release()
