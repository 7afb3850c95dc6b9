"""Parse tables cached in the user's cache folder (inspectlang.cachedir)."""

import os

from inspectlang import cachedir
from inspectlang.language.parser import grammar_text

OPTIONS = {"parser": "lalr"}


def _parses(parser) -> bool:
    return parser.parse("execute(1)\n") is not None


def test_first_run_saves_the_tables_and_later_runs_load_them(tmp_path, monkeypatch):
    monkeypatch.setenv(cachedir.ENV, str(tmp_path / "cache"))
    assert _parses(cachedir.cached_lark(grammar_text(), **OPTIONS))
    (saved,) = (tmp_path / "cache").iterdir()
    assert saved.name.startswith("grammar-") and saved.stat().st_size > 0
    stamp = saved.stat().st_mtime_ns
    assert _parses(cachedir.cached_lark(grammar_text(), **OPTIONS))
    assert saved.stat().st_mtime_ns == stamp  # loaded, not rebuilt
    assert [p.name for p in (tmp_path / "cache").iterdir()] == [saved.name]  # no temp file left


def test_a_damaged_cache_file_is_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv(cachedir.ENV, str(tmp_path))
    cachedir.cached_lark(grammar_text(), **OPTIONS)
    (saved,) = tmp_path.iterdir()
    saved.write_bytes(b"not a pickle\n")
    assert _parses(cachedir.cached_lark(grammar_text(), **OPTIONS))


def test_an_unwritable_or_disabled_cache_still_parses(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv(cachedir.ENV, str(blocker / "cache"))  # under a file: cannot be made
    assert _parses(cachedir.cached_lark(grammar_text(), **OPTIONS))
    monkeypatch.setenv(cachedir.ENV, "")
    assert cachedir.user_cache_dir() is None
    assert _parses(cachedir.cached_lark(grammar_text(), **OPTIONS))


def test_the_default_folder_follows_xdg(tmp_path, monkeypatch):
    monkeypatch.delenv(cachedir.ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    if os.name == "posix" and os.uname().sysname == "Linux":
        assert cachedir.user_cache_dir() == tmp_path / "inspectlang"


def test_the_real_parser_loads_its_tables_with_its_transformer(tmp_path, monkeypatch):
    from inspectlang.language import parser

    monkeypatch.setenv(cachedir.ENV, str(tmp_path))
    first = parser._Parser()
    (saved,) = tmp_path.iterdir()
    stamp = saved.stat().st_mtime_ns
    second = parser._Parser()  # the transformer and the comment callback are not pickled
    assert saved.stat().st_mtime_ns == stamp
    for instance in (first, second):
        program = instance.parse("execute(1)  # here\n", None)
        assert program.body[0].goal == "1" and program.body[0].comments.trailing == " here"
