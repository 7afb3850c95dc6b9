"""The TOML files inspectlang reads and writes (``library.toml``, rig files): one writer, one
key-to-line locator, and one reading of TOML syntax errors as file, line and column.

The owners of the two formats (``inspectlang.library`` and ``inspectlang.sim.rig``) keep their
schemas and messages; this module only knows TOML. It imports nothing from inspectlang but
the cache of parsed texts (:mod:`inspectlang.cachedir`).
"""

from __future__ import annotations

import re
from typing import Any, Callable

from inspectlang._dataclasses import dataclass

# --- syntax errors ----------------------------------------------------------------------------


@dataclass(frozen=True)
class SyntaxProblem:
    """Where and what a TOML syntax error is: ``message`` without tomllib's "(at line L,
    column C)", ``text`` with it (``str(err)``), and the offending line of the source."""

    message: str
    text: str
    line: int | None
    column: int | None
    source_line: str | None


# Patterns as text, compiled (and kept by ``re``) when first used: a library read without a mistake
# uses none of them, and compiling them cost start-up time.
_AT = r"\(at line (\d+), column (\d+)\)"


def syntax_problem(err: tomllib.TOMLDecodeError, text: str) -> SyntaxProblem:
    """The line, column and message of ``err``, raised by ``tomllib.loads(text)``."""
    whole = str(err)
    line, column = getattr(err, "lineno", None), getattr(err, "colno", None)
    message = getattr(err, "msg", None) or whole
    match = re.search(_AT, whole)
    if line is None and match:
        line, column = int(match.group(1)), int(match.group(2))
        message = whole[: match.start()].strip()
    lines = text.splitlines()
    source = lines[line - 1] if line and 0 < line <= len(lines) else None
    return SyntaxProblem(message, whole, line, column, source)


def loads(text: str, error: Callable[[SyntaxProblem], Exception]) -> dict[str, Any]:
    """``tomllib.loads(text)``; a syntax error raises ``error(problem)`` instead.

    A text read before comes from the user's cache folder (:func:`cachedir.cached_data`: the
    same data, as marshal reads it back), without importing tomllib: that import, with datetime,
    was the largest part of what the start-up of ``check`` costs beyond ``fmt``. A text with a
    mistake is parsed every time, so that its error is raised."""
    from inspectlang.cachedir import cached_data

    data = cached_data("toml", text, lambda text: _parse(text, error))
    return data if isinstance(data, dict) else _parse(text, error)  # a damaged entry: parse


def _parse(text: str, error: Callable[[SyntaxProblem], Exception]) -> dict[str, Any]:
    import tomllib

    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error(syntax_problem(err, text)) from None


# --- finding a key's line ---------------------------------------------------------------------

_PART = r"""(?:[A-Za-z0-9_-]+|"[^"]*"|'[^']*')"""
_HEADER = rf"^\s*(\[\[?)\s*({_PART}(?:\s*\.\s*{_PART})*)\s*\]\]?\s*(?:#.*)?$"
_KEY = r"""^\s*(?:"([^"]*)"|'([^']*)'|([A-Za-z0-9_-]+))\s*="""
_INDEXED = r"(\w+)\[(\d+)\](?:\.(.+))?"


class Locator:
    """Finds the line of a table or key in TOML text, so that errors can point at it.

    A path is a tuple of keys, with an array of tables indexed by position:
    ``("goals", "1", "x")``, ``("controllers", 2, "to")``. ``find`` answers the key's own
    line; for an array of tables named alone, its first ``[[header]]``; for a key not written
    (a missing one), the line of its table's header.
    """

    def __init__(self, text: str | None):
        self.lines = text.splitlines() if text else []
        self.sections: dict[tuple, int] = {}  # ("goals", "1") or ("controllers", i) -> line index
        self.keys: dict[tuple, tuple[int, int]] = {}  # section + (key,) -> (line index, column)
        counts: dict[str, int] = {}
        section: tuple = ()
        header_pattern, key_pattern = re.compile(_HEADER), re.compile(_KEY)
        for i, line in enumerate(self.lines):
            header = header_pattern.match(line)
            if header:
                parts = tuple(p.strip().strip("\"'") for p in header.group(2).split("."))
                if header.group(1) == "[[":
                    counts[parts[0]] = counts.get(parts[0], -1) + 1
                    parts = (parts[0], counts[parts[0]])
                section = parts
                self.sections.setdefault(section, i)
                continue
            key = key_pattern.match(line)
            if key:
                name = next(g for g in key.groups() if g is not None)
                column = len(line) - len(line.lstrip()) + 1
                self.keys.setdefault(section + (name,), (i, column))

    def find(self, path: tuple) -> tuple[int | None, int | None, str | None]:
        """(line, column, source line) of ``path``, 1-based; (None, None, None) when unknown."""
        if path in self.keys:
            index, column = self.keys[path]
        elif path in self.sections:
            index, column = self.sections[path], 1
        elif path + (0,) in self.sections:  # an array of tables: its first [[header]]
            index, column = self.sections[path + (0,)], 1
        elif path and path[:-1] in self.sections:
            index, column = self.sections[path[:-1]], 1
        else:
            return None, None, None
        return index + 1, column, self.lines[index]


def key_path(dotted: str) -> tuple:
    """A dotted key as a ``Locator`` path: ``"obstacles[2].x"`` -> ``("obstacles", 2, "x")``,
    ``"areas.1.x"`` -> ``("areas", "1", "x")``."""
    match = re.fullmatch(_INDEXED, dotted)
    if match:
        rest = match.group(3)
        return (match.group(1), int(match.group(2))) + (key_path(rest) if rest else ())
    return tuple(dotted.split(".")) if dotted else ()


# --- writing ----------------------------------------------------------------------------------

_BARE = r"[A-Za-z0-9_-]+"
_ESCAPES = {"\b": "\\b", "\n": "\\n", "\f": "\\f", "\r": "\\r", '"': '\\"', "\\": "\\\\"}


def dumps(data: dict[str, Any]) -> str:
    """TOML text for ``data``: its plain values, then its tables (``[name]``, or
    ``[name.sub]`` for a table of tables), then its arrays of tables (``[[name]]``), each
    table after a blank line. Numbers are written as floats (every number in these files is
    a measurement); arrays inline. Deterministic: the same data gives the same text."""
    lines = [f"{_key(k)} = {_value(v)}" for k, v in data.items()
             if not isinstance(v, dict) and not _is_table_array(v)]
    for key, value in data.items():
        if isinstance(value, dict):
            nested = {k: v for k, v in value.items() if isinstance(v, dict)}
            flat = {k: v for k, v in value.items() if not isinstance(v, dict)}
            if flat or not nested:
                lines += ["", f"[{_key(key)}]"]
                lines += [f"{_key(k)} = {_value(v)}" for k, v in flat.items()]
            for sub, table in nested.items():
                lines += ["", f"[{_key(key)}.{_key(sub)}]"]
                lines += [f"{_key(k)} = {_value(v)}" for k, v in table.items()]
        elif _is_table_array(value):
            for table in value:
                lines += ["", f"[[{_key(key)}]]"]
                lines += [f"{_key(k)} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and isinstance(value[0], dict)


def _key(key: str) -> str:
    return key if re.fullmatch(_BARE, key) else _string(key)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(float(value))
    if isinstance(value, str):
        return _string(value)
    return "[" + ", ".join(_value(v) for v in value) + "]"


def _string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped."""
    out = []
    for char in text:
        if char in _ESCAPES:
            out.append(_ESCAPES[char])
        elif (ord(char) < 0x20 and char != "\t") or ord(char) == 0x7F:
            out.append(f"\\u{ord(char):04x}")
        else:
            out.append(char)
    return '"' + "".join(out) + '"'
