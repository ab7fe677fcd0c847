"""Waiting in tests: one helper with a deadline, instead of hand-rolled ``while time.monotonic() < end``
loops and sleeps that hope something has happened.

    wait_until(lambda: probe.count > 3, 30, "three blocks")     # returns the predicate's true value
    deadline = Deadline(30, "the reader's first block")
    while not got():
        deadline.check()                                       # AssertionError naming what was awaited
        ...
    await wait_until_async(client_poll, 30, "an advertised channel")   # the same, in asyncio code

Timeouts are generous (the machine is shared); a wait returns as soon as the condition holds, so a
generous timeout costs nothing when things work.
"""
from __future__ import annotations

import time
from collections.abc import Awaitable, Callable
from typing import Any


class Deadline:
    """A point ``seconds`` from now, for a wait on ``what`` (named in the timeout's message)."""

    def __init__(self, seconds: float, what: str = "condition"):
        self.seconds, self.what = float(seconds), what
        self.end = time.monotonic() + self.seconds

    def left(self) -> float:
        """Seconds until the deadline (0 once passed)."""
        return max(0.0, self.end - time.monotonic())

    @property
    def passed(self) -> bool:
        return time.monotonic() >= self.end

    def check(self, detail: str | Callable[[], str] = "") -> None:
        """AssertionError if the deadline has passed; ``detail`` (or its call) is added to the message."""
        if self.passed:
            extra = detail() if callable(detail) else detail
            raise AssertionError(f"timed out after {self.seconds:g} s waiting for {self.what}"
                                 + (f"; {extra}" if extra else ""))


def wait_until(predicate: Callable[[], Any], timeout: float, what: str = "condition", poll: float = 0.05,
               detail: str | Callable[[], str] = "") -> Any:
    """Poll ``predicate`` every ``poll`` s until it returns something true, and return that; an
    AssertionError naming ``what`` (and ``detail``) once ``timeout`` s have passed."""
    deadline = Deadline(timeout, what)
    while True:
        got = predicate()
        if got:
            return got
        deadline.check(detail)
        time.sleep(min(poll, deadline.left()) or poll)


def wait_settled(count: Callable[[], int], quiet: float, timeout: float, what: str = "arrivals") -> int:
    """Wait until ``count()`` (of messages received, say) has not changed for ``quiet`` s, and return it:
    for the end of a stream whose length is not known in advance. The quiet time itself must pass (it is
    the condition); an AssertionError naming ``what`` if the count still grows after ``timeout`` s."""
    deadline = Deadline(timeout, f"{what} to stop (none for {quiet:g} s)")
    last, since = count(), time.monotonic()
    while time.monotonic() - since < quiet:
        deadline.check(f"still growing at {last}")
        time.sleep(min(0.05, quiet))
        now = count()
        if now != last:
            last, since = now, time.monotonic()
    return last


async def wait_until_async(poll: Callable[[], Awaitable[Any]], timeout: float, what: str = "condition",
                           detail: str | Callable[[], str] = "") -> Any:
    """wait_until for asyncio code: await ``poll()`` (which itself waits briefly, as a receive with a
    short timeout) until it returns something true, and return that; an AssertionError naming ``what``
    (and ``detail``) once ``timeout`` s have passed."""
    deadline = Deadline(timeout, what)
    while True:
        got = await poll()
        if got:
            return got
        deadline.check(detail)


# Our side of DDS discovery can finish before the node's: a message published in between is lost (the
# condition monitor's first 3 windows lost their model blocks in 2 of 6 runs; a fresh-clone CI run lost
# the delay controller's first command), so a test gives the node's side this long once ours has matched.
DISCOVERY_SETTLE_S = 1.0


def wait_matched(matched: Callable[[], Any], timeout: float, what: str,
                 spin: Callable[[], Any] | None = None) -> None:
    """Wait until ``matched()`` (our publishers and subscriptions see the node's), then DISCOVERY_SETTLE_S
    more for the node's side. ``spin``: called on every poll, for a test that spins its own executor
    (it should block briefly, as ``executor.spin_once(timeout_sec=0.05)``)."""
    def poll() -> Any:
        if spin is not None:
            spin()
        return matched()
    wait_until(poll, timeout, what, poll=0.0 if spin is not None else 0.05)
    settle = Deadline(DISCOVERY_SETTLE_S, "the node's side of discovery")
    while not settle.passed:
        if spin is not None:
            spin()
        else:
            time.sleep(settle.left())
