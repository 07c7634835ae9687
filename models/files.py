"""Reading the files a user names: regular files only, bounded in size, TOML as UTF-8.

A path given by a user can be anything: a FIFO (opening it blocks until a writer comes),
a device (``/dev/zero`` never ends), a binary file, a file of gigabytes. Every input file
of the project is read through :func:`read_input_file`, which refuses all of these with
an :class:`InputFileError` whose message names the file and the reason, before reading
more than ``limit`` bytes; :func:`read_toml_file` adds the UTF-8 and TOML checks and turns
any failure of the parser (also a nesting too deep for it) into one such message.
"""
from __future__ import annotations

import os
import stat
import sys
from pathlib import Path
from typing import Any

from .errors import AuvCosimError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

#: Largest input text file (scenario, parameter set, levels, design CSV) (bytes). The
#: shipped ones are below 8 KiB.
MAX_INPUT_BYTES = 1 << 20
#: Deepest nesting of tables and arrays in a TOML input file (-); the shipped ones use 3.
MAX_TOML_DEPTH = 32


class InputFileError(AuvCosimError, ValueError):
    """An input file is missing, not a regular file, too large or not readable as text."""


def _not_regular(name: str, mode: int) -> InputFileError:
    for test, kind in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return InputFileError(f"{name} is not a regular file (it is {kind})")
    return InputFileError(f"{name} is not a regular file")


def read_input_file(path: str | Path, what: str, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of the regular file ``path`` of at most ``limit`` bytes.

    ``what`` names the file in messages (``"scenario file"``). The file is opened without
    blocking and checked again after opening, so a FIFO or device put in its place between
    the check and the open is refused as well.
    """
    name = f"{what} {str(path)!r}"
    try:
        info = os.stat(path)
        if not stat.S_ISREG(info.st_mode):
            raise _not_regular(name, info.st_mode)
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
        try:
            info = os.fstat(fd)
            if not stat.S_ISREG(info.st_mode):
                raise _not_regular(name, info.st_mode)
            if info.st_size > limit:
                raise InputFileError(f"{name} is {info.st_size} bytes, more than the limit of {limit} bytes")
            chunks, size = [], 0
            while size <= limit:
                chunk = os.read(fd, limit + 1 - size)
                if not chunk:
                    break
                chunks.append(chunk)
                size += len(chunk)
        finally:
            os.close(fd)
    except InputFileError:
        raise
    except FileNotFoundError:
        raise InputFileError(f"{name} not found") from None
    except ValueError as exc:  # an embedded NUL byte in the path
        raise InputFileError(f"{what} {str(path)[:200]!r}: not a usable path ({exc})") from None
    except OSError as exc:
        raise InputFileError(f"{name} cannot be read: {exc.strerror or exc}") from None
    data = b"".join(chunks)
    if len(data) > limit:
        raise InputFileError(f"{name} is more than the limit of {limit} bytes")
    return data


def read_text_file(path: str | Path, what: str, limit: int = MAX_INPUT_BYTES) -> str:
    """:func:`read_input_file` decoded as UTF-8 (a binary file is refused naming the byte)."""
    data = read_input_file(path, what, limit)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputFileError(f"{what} {str(path)!r} is not UTF-8 text (byte {exc.start}: "
                             f"{data[exc.start:exc.start + 1]!r})") from None


def read_toml_file(path: str | Path, what: str, limit: int = MAX_INPUT_BYTES) -> dict[str, Any]:
    """The parsed TOML document of an input file; every failure is one :class:`InputFileError`."""
    text = read_text_file(path, what, limit)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputFileError(f"{what} {str(path)!r} is not valid TOML: {exc}") from None
    except RecursionError:
        doc = None
    except (ValueError, TypeError, MemoryError) as exc:  # anything else the parser may raise
        raise InputFileError(f"{what} {str(path)!r} cannot be parsed: {type(exc).__name__}") from None
    if doc is None or _depth(doc) > MAX_TOML_DEPTH:
        raise InputFileError(f"{what} {str(path)!r} is nested more than {MAX_TOML_DEPTH} levels deep")
    return doc


def _depth(doc: Any) -> int:
    """The nesting depth of tables and arrays in a parsed document (iterative)."""
    deepest, todo = 0, [(doc, 1)]
    while todo:
        value, level = todo.pop()
        children = value.values() if isinstance(value, dict) else value if isinstance(value, list) else None
        if children is None:
            continue
        deepest = max(deepest, level)
        if deepest > MAX_TOML_DEPTH:
            break
        todo.extend((child, level + 1) for child in children)
    return deepest


__all__ = ["MAX_INPUT_BYTES", "MAX_TOML_DEPTH", "InputFileError", "read_input_file", "read_text_file", "read_toml_file"]
