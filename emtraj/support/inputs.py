"""Reading input files: bounded in size, UTF-8 only, and bounded in nesting before parsing.

A motor table, a URDF or a solution file that is not what it should be (a device such as
``/dev/zero``, a 10 GB file, a Latin-1 byte, an array nested 100 000 deep that would overflow the
parser's recursion) is refused here with one message that names the file and says what is
expected, before any parser sees it.
"""

from __future__ import annotations

import json
import os
import stat
import tomllib
from collections.abc import Callable
from typing import Any

#: The largest input file read [bytes]: a motor table or a solution file is a few kB, the largest
#: URDFs a few MB (meshes are separate files).
MAX_INPUT_BYTES = 64 * 1024 * 1024

#: The deepest nesting of arrays and tables (TOML) or arrays and objects (JSON) accepted. A motor
#: table nests 3 deep, a solution file 4; the parsers recurse once per level.
MAX_NESTING = 64

ErrorFactory = Callable[[str], Exception]


def read_text(path: str | os.PathLike, what: str, error: ErrorFactory,
              max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes``.

    ``what`` says what the file is (``"the motor table"``); ``error(problem)`` makes the error to
    raise (it adds the file name: the problem does not say it). An empty path, a folder, a
    device or FIFO, a file that is too large or not UTF-8 (with the byte offset of the first bad
    byte) are refused.
    """
    data = read_bytes(path, what, error, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise error(
            f"not UTF-8 text: byte 0x{data[exc.start]:02x} at offset {exc.start} "
            f"(line {line}) is not valid UTF-8; save {what} as UTF-8"
        ) from None


def read_bytes(path: str | os.PathLike, what: str, error: ErrorFactory,
               max_bytes: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``; refused as :func:`read_text` says."""
    name = os.fspath(path)
    if name == "":
        raise error(f"an empty file name; expected the path of {what}")
    try:
        info = os.stat(name)  # before opening: opening a FIFO would block
        if stat.S_ISDIR(info.st_mode):
            raise error(f"is a folder; expected {what} (a file)")
        if not stat.S_ISREG(info.st_mode):
            raise error(f"is not a regular file (a device, FIFO or socket); "
                        f"expected {what} (a file)")
        if info.st_size > max_bytes:
            raise error(f"{info.st_size} bytes, more than the {max_bytes} bytes "
                        f"accepted for {what}")
        with open(name, "rb") as file:
            data = file.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"cannot read {what} ({exc.strerror or exc})") from None
    if len(data) > max_bytes:
        raise error(f"more than the {max_bytes} bytes accepted for {what}")
    return data


def load_toml(path: str | os.PathLike, what: str, error: ErrorFactory) -> dict[str, Any]:
    """The parsed TOML file, read with :func:`read_text` and refused when nested too deep."""
    text = read_text(path, what, error)
    _check_nesting(toml_depth(text), path, what, error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"not valid TOML ({exc})") from None
    except ValueError as exc:  # an integer of more than 4300 digits
        raise error(f"holds a number that cannot be read ({str(exc).split(';')[0]})") from None


def load_json(path: str | os.PathLike, what: str, error: ErrorFactory) -> Any:
    """The parsed JSON file, read with :func:`read_text` and refused when nested too deep."""
    text = read_text(path, what, error)
    _check_nesting(json_depth(text), path, what, error)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(
            f"not a valid JSON file (line {exc.lineno}, column {exc.colno}: "
            f"{exc.msg}); it may be truncated"
        ) from None
    except ValueError as exc:  # an integer of more than 4300 digits
        raise error(f"holds a number that cannot be read ({str(exc).split(';')[0]})") from None


def _check_nesting(depth: tuple[int, int], path, what: str, error: ErrorFactory) -> None:
    deepest, offset = depth
    if deepest > MAX_NESTING:
        raise error(
            f"nested {MAX_NESTING + 1} or more levels deep (at offset "
            f"{offset}); {what} is expected to nest at most {MAX_NESTING} levels"
        )


def json_depth(text: str) -> tuple[int, int]:
    """The deepest nesting of ``[`` and ``{`` outside JSON strings, and the offset where the
    nesting first exceeds :data:`MAX_NESTING` (else where it is deepest). Linear time, no
    recursion; it does not validate the JSON.
    """
    depth = deepest = where = 0
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == '"':
            i += 1
            while i < n and text[i] != '"':
                i += 2 if text[i] == "\\" else 1
        elif c in "[{":
            depth += 1
            if depth > deepest:
                deepest, where = depth, i
                if depth > MAX_NESTING:
                    return deepest, where
        elif c in "]}":
            depth -= 1
        i += 1
    return deepest, where


def toml_depth(text: str) -> tuple[int, int]:
    """As :func:`json_depth`, for the inline arrays ``[...]`` and inline tables ``{...}`` of TOML:
    strings (basic, literal, multi-line) and comments are skipped; a ``[`` opening a line is a
    table header and does not nest.
    """
    depth = deepest = where = 0
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == "#":
            while i < n and text[i] != "\n":
                i += 1
            continue
        if c in "\"'":
            triple = text.startswith(c * 3, i)
            close = c * 3 if triple else c
            i += len(close)
            while i < n and not text.startswith(close, i):
                if c == '"' and text[i] == "\\":
                    i += 1
                elif not triple and text[i] == "\n":
                    break
                i += 1
            i += len(close)
            continue
        if c == "[" and depth == 0 and _opens_line(text, i):
            # a [table] or [[array of tables]] header: skip to the end of the line
            while i < n and text[i] != "\n":
                i += 1
            continue
        if c in "[{":
            depth += 1
            if depth > deepest:
                deepest, where = depth, i
                if depth > MAX_NESTING:
                    return deepest, where
        elif c in "]}":
            depth = max(depth - 1, 0)
        i += 1
    return deepest, where


def _opens_line(text: str, i: int) -> bool:
    start = text.rfind("\n", 0, i) + 1
    return text[start:i].strip() == ""
