"""The command line's arguments checked before any work: argparse types for numbers (a value out of range is
refused by argparse, exit 2) and the paths results are written to (ValueError)."""
import argparse
import math
import os
from pathlib import Path


def _duration(text: str, positive: bool) -> float:
    """``text`` as a duration [s]: a finite number, > 0 if ``positive``, else >= 0 (ArgumentTypeError)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not (math.isfinite(value) and (value > 0 if positive else value >= 0)):
        bound = '>' if positive else '>='
        raise argparse.ArgumentTypeError(f'must be a finite number of seconds {bound} 0, got {text}')
    return value


def seconds(text: str) -> float:
    """A duration [s]: a finite number >= 0."""
    return _duration(text, positive=False)


def positive_seconds(text: str) -> float:
    """A duration [s]: a finite number > 0."""
    return _duration(text, positive=True)


def count(text: str) -> int:
    """A count: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if value < 0:
        raise argparse.ArgumentTypeError(f'must be >= 0, got {text}')
    return value


def output_file(option: str, path, made=()) -> None:
    """ValueError unless ``path`` can be written as a file: a name, not a folder, in a folder that exists (or
    one of ``made``, the folders the command makes first). Checked before the work whose result goes there."""
    if path is None:
        return
    p = Path(path)
    if not str(path) or p.is_dir() or str(path).endswith(os.sep):
        raise ValueError(f'{option}: needs a file name, got {str(path)!r}{" (a folder)" if str(path) else ""}')
    folder = p.resolve().parent
    if not folder.is_dir() and folder not in [Path(m).resolve() for m in made]:
        raise ValueError(f'{option}: no folder {folder} for {path}')


def output_folder(option: str, path, new: bool = False) -> None:
    """ValueError unless ``path`` can be made (with its missing parents) or, unless ``new``, filled as a
    folder: a name, neither a file nor under one."""
    if path is None:
        return
    p = Path(path)
    if not str(path) or p.is_file() or (new and p.exists()):
        why = 'is a file' if p.is_file() else 'exists already' if str(path) else 'is empty'
        raise ValueError(f'{option}: {str(path)!r} {why}; it needs {"a new" if new else "a"} folder')
    blocked = next((a for a in p.absolute().parents if a.exists()), None)
    if blocked is not None and not blocked.is_dir():
        raise ValueError(f'{option}: cannot make {path}: {blocked} is a file')
