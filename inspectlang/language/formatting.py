"""Reading .insp files and formatting them in place (what `inspectlang fmt` does)."""

from __future__ import annotations

import os
import re
import stat
import tempfile
from pathlib import Path

from inspectlang._dataclasses import dataclass
from inspectlang.errors import UsageError
from inspectlang.language.ast import Program
from inspectlang.language.parser import parse


@dataclass(frozen=True)
class FormatResult:
    """The outcome of formatting one file: ``changed`` when its text was not canonical."""

    path: str
    changed: bool
    diff: str  # unified diff from the file to its canonical form ("" when unchanged)


def read_source(path: str | os.PathLike) -> bytes:
    """The bytes of an .insp file; a missing or unreadable path is a UsageError."""
    path = Path(path)
    if not path.is_file():
        what = "a folder, not a file" if path.is_dir() else "no such file"
        raise UsageError(what, file=str(path), hint="give the path of an .insp program")
    try:
        return path.read_bytes()
    except OSError as err:
        raise UsageError(f"cannot read the file ({err.strerror})", file=str(path)) from None


def load_program(path: str | os.PathLike) -> Program:
    """Parse the .insp file at ``path`` (errors name the file)."""
    return parse(read_source(path), filename=str(path))


def canonical(data: bytes | str, filename: str | None = None) -> str:
    """The canonical text of a program given as text or bytes, with the line ends the
    input uses (CR LF stays CR LF, a lone CR stays CR; LF when it has none)."""
    from inspectlang.language.printer import pretty  # only here: check and expand need no printer

    text = pretty(parse(data, filename=filename))
    ending = line_ending(data)
    return text if ending == "\n" else text.replace("\n", ending)


_FIRST_LINE_END = re.compile(r"\r\n?|\n")


def line_ending(data: bytes | str) -> str:
    """The line end a file uses: its first one (a mixed file gets the style it starts
    with), or LF when it has none."""
    if isinstance(data, (bytes, bytearray)):
        data = bytes(data[: data.find(b"\n") + 1 or len(data)]).decode("latin-1")
    match = _FIRST_LINE_END.search(data)
    return match.group() if match else "\n"


def unified_diff(old: str, new: str, name: str) -> str:
    """The diff ``fmt --check``/``--diff`` prints, from ``old`` to its canonical form ``new``;
    ``patch -p0`` applies it (a last line without a newline is marked as diff(1) does)."""
    from difflib import unified_diff as diff_lines

    lines = diff_lines(old.splitlines(keepends=True), new.splitlines(keepends=True),
                       fromfile=name, tofile=name,
                       fromfiledate="(original)", tofiledate="(formatted)")
    marker = "\n\\ No newline at end of file\n"
    return "".join(line if line.endswith(("\n", "\r")) else line + marker for line in lines)


def format_file(path: str | os.PathLike, check: bool = False) -> FormatResult:
    """Format ``path`` in place (atomically, keeping its permissions), or with ``check``
    only report whether it is canonical. The file is untouched when it does not parse."""
    name = str(path)
    data = read_source(path)
    new = canonical(data, name)
    old = data.decode("utf-8")  # parse() succeeded, so this is valid UTF-8
    if old == new:
        return FormatResult(name, False, "")
    if not check:
        _replace_keeping_mode(Path(path).resolve(), new)  # through a symlink, not over it
    return FormatResult(name, True, unified_diff(old, new, name))


def _replace_keeping_mode(path: Path, text: str) -> None:
    """Write ``text`` beside ``path`` and move it over ``path`` in one step, with the
    permissions ``path`` had (a formatter must not change who may read a file)."""
    try:
        mode = stat.S_IMODE(os.stat(path).st_mode)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as err:
        raise UsageError(f"cannot write the formatted file ({err.strerror})", file=str(path),
                         hint="check the folder's permissions, or use fmt --check") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as handle:  # ends as given
            handle.write(text)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException as err:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(err, OSError):
            raise UsageError(f"cannot write the formatted file ({err.strerror})",
                             file=str(path)) from None
        raise
