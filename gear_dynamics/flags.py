"""Checked command-line flags: argparse types that refuse a meaningless value where it is parsed.

    p = Parser(prog="gear-dynamics")                       # one-line errors, exit 2
    p.add_argument("--points", type=count(1, 100_000), default=51)
    p.add_argument("--dt", type=positive("s"))
    p.add_argument("--rate", type=number(0.01, 1000.0, what="playback speed factor"))

Every numeric flag of the ``gear-dynamics`` commands (and of the player's ``ros2 run`` entry)
goes through one of these types, so zero, negative, NaN and infinite steps, counts, strides,
delays, rates and tolerances are refused before anything is read, allocated or integrated,
with one line that names the flag, the value and what was expected:

    error: command line: --points = 0: expected an integer in [1, 100000]

Checks that need several flags (a grid's size, a step longer than the run) belong to the
command and raise ``ConfigError(SOURCE, flag, value, expected)`` with the same wording.
"""
from __future__ import annotations

import argparse
import math
import re
import sys

SOURCE = "command line"          # the ConfigError source of every flag check


class FlagValueError(argparse.ArgumentTypeError):
    """A flag's text that is not a value of its type; ``Parser`` prints it as 'FLAG = TEXT: expected ...'."""

    def __init__(self, text: str, expected: str):
        self.text = text
        self.expected = expected
        super().__init__(f"{text}: expected {expected}")


_FLAG_VALUE = re.compile(r"^argument (?P<flag>[^:]+): (?P<rest>.*: expected .*)$", re.S)


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are the project's one line on stderr (exit 2), for its
    subparsers too (argparse makes them of the parent's class)."""

    def error(self, message: str):
        m = _FLAG_VALUE.match(message)
        if m:      # 'argument --points: 0: expected ...' -> '--points = 0: expected ...'
            message = f"{m['flag'].split('/')[-1]} = {m['rest']}"
        else:
            message = f"{self.prog}: {message}"
        print(f"error: {SOURCE}: {message}", file=sys.stderr)
        sys.exit(2)


def _interval(low, high, low_open: bool) -> str:
    def shown(v):
        return str(v) if isinstance(v, int) else f"{v:g}"
    if high is None:
        return f"{'>' if low_open else '>='} {shown(low)}"
    return f"in {'(' if low_open else '['}{shown(low)}, {shown(high)}]"


def number(low: float = -math.inf, high: float | None = None, *, low_open: bool = False, unit: str = "",
           what: str = "number"):
    """A finite float in [low, high] (``low_open``: (low, high]); ``what`` and ``unit`` name it in the message."""
    bound = "" if low == -math.inf and high is None else " " + _interval(low, high, low_open)
    expected = f"a finite {what}{bound}" + (f" ({unit})" if unit else "")

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise FlagValueError(text, expected) from None
        ok = math.isfinite(value) and (value > low if low_open else value >= low) and (high is None or value <= high)
        if not ok:
            raise FlagValueError(text, expected)
        return value
    parse.__name__ = "number"
    return parse


def positive(unit: str = "", what: str = "number", high: float | None = None):
    """A finite float > 0 (at most ``high``)."""
    return number(0.0, high, low_open=True, unit=unit, what=what)


def non_negative(unit: str = "", what: str = "number", high: float | None = None):
    """A finite float >= 0 (at most ``high``)."""
    return number(0.0, high, unit=unit, what=what)


def finite(unit: str = "", what: str = "number"):
    """Any finite float (no NaN, no inf)."""
    return number(unit=unit, what=what)


def count(low: int = 1, high: int | None = None, what: str = "an integer"):
    """An integer in [low, high]. '1e9' is read as the integer it spells, so a count too large is
    refused for its size (naming the bound), not for its spelling."""
    expected = f"{what} {_interval(low, high, False)}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            try:
                as_float = float(text)
            except ValueError:
                raise FlagValueError(text, expected) from None
            if not (math.isfinite(as_float) and as_float == int(as_float)):
                raise FlagValueError(text, expected) from None
            value = int(as_float)
        if value < low or (high is not None and value > high):
            raise FlagValueError(text, expected)
        return value
    parse.__name__ = "count"
    return parse
