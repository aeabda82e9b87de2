"""argparse types for the command line's numbers: a value out of range is refused by argparse (exit 2)."""
import argparse
import math


def seconds(text: str) -> float:
    """A duration [s]: a finite number >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f'must be a finite number of seconds >= 0, got {text}')
    return value


def count(text: str) -> int:
    """A count: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be >= 0, got {text}')
    return value
