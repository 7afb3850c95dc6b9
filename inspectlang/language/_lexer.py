"""Lark's contextual lexer, with each terminal's regular expression compiled once, not once per state.

In each LALR state Lark's contextual lexer matches one alternation of the terminals the state
accepts, ``(?P<A>...)|(?P<B>...)|...`` (and, for a terminal such as ``NAME`` that can spell a
keyword, one of the keywords), compiled by Python's ``re``, in Python, the first time the state
is met: 16 different ones for an 8-line program, about a tenth of the start-up of ``fmt``,
``check`` and ``expand`` beyond ``import lark`` (docs/benchmarks.md, "Start-up, tenth session").

An alternation matched at a position gives its first alternative that matches there (nothing
follows the alternation to make ``re`` try another), and a full match the first alternative
that matches the whole text. So trying the same terminals one by one, in the same order, finds
the same token, and each terminal's pattern is compiled once for every state (``re`` keeps
it). A state that has matched :data:`ALTERNATION_AFTER` tokens, in a long program, gets Lark's
alternation after all, which matches faster. The lexer is handed to Lark through its
``_plugins`` option (the hook lark-cython uses); :func:`plugins` gives none when this Lark's
lexer module lacks a name it needs, and Lark's own lexer runs.
"""

from __future__ import annotations

import functools

from lark import lexer as _lark_lexer
from lark.utils import classify

ALTERNATION_AFTER = 64  # tokens one state matches one terminal at a time before its alternation

_NEEDED = ("BasicLexer", "CallChain", "ContextualLexer", "PatternRE", "PatternStr", "Scanner",
           "UnlessCallback", "_get_match")


class _Scanner(_lark_lexer.Scanner):
    """Lark's Scanner (its fields, ``match`` and ``fullmatch``), compiling its alternation only
    after :data:`ALTERNATION_AFTER` uses; until then each terminal is tried on its own."""

    def __init__(self, terminals, g_regex_flags, re_, use_bytes):
        self.terminals = terminals
        self.g_regex_flags = g_regex_flags
        self.re_ = re_
        self.use_bytes = use_bytes
        self.allowed_types = {t.name for t in self.terminals}
        self._mres = None
        self._one_by_one = [(t.name, re_.compile(t.pattern.to_regexp(), g_regex_flags))
                            for t in terminals]
        self._left = ALTERNATION_AFTER

    def _alternation(self) -> bool:
        """Whether to match with the alternation: on the use that reaches the limit, compile it
        and become Lark's own Scanner (whose methods then run with nothing in between)."""
        self._left -= 1
        if self._left > 0:
            return False
        self._mres = self._build_mres(self.terminals, len(self.terminals))
        self.__class__ = _lark_lexer.Scanner
        return True

    def match(self, text, pos):
        if self._alternation():
            return self.match(text, pos)
        if isinstance(text, str):  # Lark before 1.3 passes the text itself
            string, end = text, len(text)
        else:
            string, end = text.text, text.end
        for name, pattern in self._one_by_one:
            found = pattern.match(string, pos, end)
            if found:
                return found.group(0), name
        return None

    def fullmatch(self, text: str):
        if self._alternation():
            return self.fullmatch(text)
        for name, pattern in self._one_by_one:
            if pattern.fullmatch(text):
                return name
        return None


@functools.lru_cache(maxsize=1024)
def _spells(re_, regexp: str, keyword: str, flags) -> bool:
    """Whether the terminal ``regexp`` matches all of ``keyword`` (asked once for every state)."""
    return keyword == _lark_lexer._get_match(re_, regexp, keyword, flags)


def _create_unless(terminals, g_regex_flags, re_, use_bytes):
    """Lark's ``_create_unless`` (keywords that a pattern terminal also matches become a callback
    that retypes the token), with the callback's scanner a :class:`_Scanner`, and each pair of
    terminals compared once for all states."""
    PatternRE, PatternStr = _lark_lexer.PatternRE, _lark_lexer.PatternStr
    tokens_by_type = classify(terminals, lambda t: type(t.pattern))
    assert len(tokens_by_type) <= 2, tokens_by_type.keys()
    embedded_strs = set()
    callback = {}
    for retok in tokens_by_type.get(PatternRE, []):
        unless = []
        regexp = retok.pattern.to_regexp()
        for strtok in tokens_by_type.get(PatternStr, []):
            if strtok.priority != retok.priority:
                continue
            s = strtok.pattern.value
            if _spells(re_, regexp, s, g_regex_flags):
                unless.append(strtok)
                if strtok.pattern.flags <= retok.pattern.flags:
                    embedded_strs.add(strtok)
        if unless:
            callback[retok.name] = _lark_lexer.UnlessCallback(
                _Scanner(unless, g_regex_flags, re_, use_bytes=use_bytes))
    new_terminals = [t for t in terminals if t not in embedded_strs]
    return new_terminals, callback


class _BasicLexer(_lark_lexer.BasicLexer):
    """Lark's BasicLexer, whose scanners are :class:`_Scanner` (``_build_scanner`` as Lark's)."""

    def _build_scanner(self):
        if self.use_bytes:  # not this grammar's case: Lark's own
            return super()._build_scanner()
        terminals, self.callback = _create_unless(self.terminals, self.g_regex_flags, self.re,
                                                  self.use_bytes)
        assert all(self.callback.values())
        for type_, f in self.user_callbacks.items():
            if type_ in self.callback:
                # Already a callback there, probably UnlessCallback
                self.callback[type_] = _lark_lexer.CallChain(self.callback[type_], f,
                                                             lambda t: t.type == type_)
            else:
                self.callback[type_] = f
        return _Scanner(terminals, self.g_regex_flags, self.re, self.use_bytes)


class ContextualLexer(_lark_lexer.ContextualLexer):
    """Lark's ContextualLexer whose per-state lexers are :class:`_BasicLexer`."""

    BasicLexer = _BasicLexer


def plugins() -> dict:
    """Lark's ``_plugins`` option for this lexer; empty when this Lark's lexer module differs
    from the one this was written against (Lark's own lexer then runs)."""
    if not all(hasattr(_lark_lexer, name) for name in _NEEDED) or \
            not hasattr(_lark_lexer.ContextualLexer, "BasicLexer") or \
            not hasattr(_lark_lexer.BasicLexer, "_build_scanner"):
        return {}
    return {"ContextualLexer": ContextualLexer}
