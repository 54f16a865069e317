"""argparse value types shared by the subcommands: a bad value is refused while parsing, as one
``error: argument --flag: ...`` line (exit 2) before anything is imported or written."""

from __future__ import annotations

import argparse
import math


def _number(kind: type, minimum: float, text: str, inclusive: bool = True):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {'an integer' if kind is int else 'a number'}, got {text!r}") from None
    if not math.isfinite(value) or (value < minimum if inclusive else value <= minimum):
        raise argparse.ArgumentTypeError(f"must be {'>=' if inclusive else '>'} {minimum:g}, got {text}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (counts: episodes, steps, sizes)."""
    return _number(int, 1, text)


def nonnegative_int(text: str) -> int:
    """An integer >= 0."""
    return _number(int, 0, text)


def nonnegative_float(text: str) -> float:
    """A finite number >= 0 (noise magnitudes)."""
    return _number(float, 0.0, text)


def positive_float(text: str) -> float:
    """A finite number > 0 (rates, limits)."""
    return _number(float, 0.0, text, inclusive=False)
