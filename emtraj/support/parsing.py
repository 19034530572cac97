"""Numbers read from text: strict, finite, in a documented range.

Python's ``float()`` reads far more than a user means by a number: ``"1_0"`` is 10.0,
``"infinity"``, ``"nan"`` and ``" 1 "`` are accepted, and ``float(10**400)`` raises
:class:`OverflowError`. Every number emtraj reads from a command-line flag or from a URDF
attribute goes through :func:`parse_float` (or :func:`parse_int`) instead: plain decimal notation
only (``-0.5``, ``2``, ``1e-3``, ``.5``), finite, inside the range the caller documents, with
``-0`` read as ``0.0``. Numbers that a parser has already turned into Python numbers (TOML, JSON)
or that a caller passes to a function go through :func:`check_number` (or :func:`check_integer`).

Each function raises ``error(message)``, the caller's error class, so that the message can name the
file, flag, link, joint or field at fault.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable

#: A decimal number: optional sign, digits with an optional fraction (or a fraction alone), an
#: optional exponent. ASCII digits only (``float`` also reads Arabic-Indic and other digits), no
#: underscores, no hexadecimal, no "inf" or "nan".
DECIMAL = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")

#: A decimal integer: optional sign and digits only.
INTEGER = re.compile(r"[+-]?[0-9]+")

#: The largest magnitude accepted where a caller gives no range: far beyond any physical value in
#: SI units, and small enough that squares and products of two such values stay finite.
LARGEST = 1e150

#: Integers longer than this many digits are refused before conversion (Python limits int/str
#: conversion to 4300 digits; no count emtraj reads needs more than a few).
MAX_INTEGER_DIGITS = 18

ErrorFactory = Callable[[str], Exception]


def parse_float(
    text: str,
    what: str,
    error: ErrorFactory,
    *,
    low: float = -LARGEST,
    high: float = LARGEST,
    low_open: bool = False,
    high_open: bool = False,
    unit: str = "",
    expected: str = "",
) -> float:
    """The finite float written as ``text`` in plain decimal notation, in [low, high].

    ``what`` names the value in messages (``"--mu"``, ``"joint 'elbow': <limit effort>"``);
    ``low_open`` and ``high_open`` make the bounds exclusive; ``unit`` is appended to the range
    in messages and ``expected`` says what the value is (:func:`check_number`). ``-0`` is
    returned as ``0.0``.
    """
    stripped = text.strip() if isinstance(text, str) else text
    if not isinstance(stripped, str) or not DECIMAL.fullmatch(stripped):
        bounds = _range(low, high, low_open, high_open, unit)
        raise error(
            f"{what}: {text!r} is not a number; expected a plain decimal number such as 0.5, "
            f"-2 or 1e-3 (no underscores, hexadecimal, inf or nan){bounds}"
        )
    value = float(stripped)  # cannot overflow to an exception: '1e999' gives inf
    return check_number(value, what, error, low=low, high=high, low_open=low_open,
                        high_open=high_open, unit=unit, expected=expected)


def check_number(
    value: object,
    what: str,
    error: ErrorFactory,
    *,
    low: float = -LARGEST,
    high: float = LARGEST,
    low_open: bool = False,
    high_open: bool = False,
    unit: str = "",
    expected: str = "",
) -> float:
    """``value`` (an int or float already parsed, e.g. from TOML or JSON, or given to a function)
    as a finite float in [low, high]; booleans, strings, huge integers, inf and nan are refused.

    Every message starts with ``what`` (the file, flag, field or argument; empty when ``error``
    names it already, as :class:`~emtraj.errors.MotorTableError` does), says what was got and
    what is expected: ``expected`` names the quantity (``"a transfer time"``, default "a
    number"), followed by the range and ``unit`` (``in (0, 3600] s``, ``> 0 Hz``); without
    ``expected``, a number out of a two-sided range is "outside the accepted range". A bound not
    given is :data:`LARGEST` in magnitude. ``low_open`` and ``high_open`` make the bounds
    exclusive.
    """
    bounds = _range(low, high, low_open, high_open, unit)
    got = f"{what}: got " if what else "got "
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise error(f"{got}{value!r}, expected {expected or 'a number'}{bounds}")
    if isinstance(value, int) and abs(value) > LARGEST:
        raise error(f"{got}an integer of {len(str(abs(value)))} digits, "
                    f"expected {expected or 'a number'}{bounds}")
    number = float(value)
    if not math.isfinite(number):
        raise error(f"{got}{number!r}, expected {expected or 'a finite number'}{bounds}")
    below = number <= low if low_open else number < low
    above = number >= high if high_open else number > high
    if below or above:
        if bounds.startswith(" in ") and not expected:
            raise error(f"{got}{number!r}, outside the accepted range{bounds}")
        beyond = (f", beyond the largest magnitude accepted ({LARGEST:g});"
                  if abs(number) > LARGEST else ",")
        raise error(f"{got}{number!r}{beyond} expected {expected or 'a number'}{bounds}")
    return number + 0.0  # -0.0 + 0.0 is +0.0


def check_integer(value: object, what: str, error: ErrorFactory, *, low: int, high: int) -> int:
    """``value`` (parsed already, e.g. from JSON) as an integer in [low, high]; booleans, floats
    and strings are refused (messages as :func:`check_number`'s).
    """
    if isinstance(value, bool) or not isinstance(value, int):
        raise error(f"{what}: got {value!r}, expected an integer in [{low}, {high}]")
    if not low <= value <= high:
        shown = (repr(value) if len(str(abs(value))) <= MAX_INTEGER_DIGITS
                 else f"an integer of {len(str(abs(value)))} digits")
        raise error(f"{what}: got {shown}, expected an integer in [{low}, {high}]")
    return value


def parse_int(text: str, what: str, error: ErrorFactory, *, low: int, high: int) -> int:
    """The decimal integer written as ``text``, in [low, high] (no underscores, no other bases)."""
    stripped = text.strip() if isinstance(text, str) else text
    if (not isinstance(stripped, str) or not INTEGER.fullmatch(stripped)
            or len(stripped.lstrip("+-")) > MAX_INTEGER_DIGITS):
        raise error(f"{what}: {text!r} is not a whole number; expected an integer in "
                    f"[{low}, {high}]")
    value = int(stripped)
    if not low <= value <= high:
        raise error(f"{what}: got {value}, expected an integer in [{low}, {high}]")
    return value


def _range(low: float, high: float, low_open: bool, high_open: bool, unit: str) -> str:
    """`` in [low, high] unit``, `` > low unit`` (no upper bound), `` <= high unit`` (no lower
    bound), or nothing (neither).
    """
    suffix = f" {unit}" if unit else ""
    if low == -LARGEST and high == LARGEST:
        return ""
    if high == LARGEST:
        return f" {'>' if low_open else '>='} {low:g}{suffix}"
    if low == -LARGEST:
        return f" {'<' if high_open else '<='} {high:g}{suffix}"
    return f" in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}{suffix}"


def decimal_option(text: str) -> float:
    """An argparse ``type=``: :func:`parse_float` of a flag's value (argparse names the flag)."""
    return parse_float(text, "value", argparse.ArgumentTypeError)


def integer_option(text: str) -> int:
    """An argparse ``type=``: a decimal integer of at most :data:`MAX_INTEGER_DIGITS` digits."""
    return parse_int(text, "value", argparse.ArgumentTypeError, low=-10**MAX_INTEGER_DIGITS,
                     high=10**MAX_INTEGER_DIGITS)
