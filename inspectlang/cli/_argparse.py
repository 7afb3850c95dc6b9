"""argparse, imported without gettext when nothing has imported gettext yet.

argparse imports ``gettext`` (and through it ``locale``) only to translate its own messages,
and no catalog for them ships with Python, so every message comes back unchanged. Those two
imports were about a sixth of the start-up of ``fmt``, ``check`` and ``expand`` beyond the
floor of ``import lark``. So while argparse is imported, ``gettext`` is a stand-in whose two
functions return the message, which is what the real ones return here; the stand-in leaves
``sys.modules`` at once, so anything that imports gettext later gets the real module.
"""

from __future__ import annotations

import sys
import types


def _without_gettext():
    if "argparse" in sys.modules or "gettext" in sys.modules:
        import argparse

        return argparse
    stand_in = types.ModuleType("gettext")
    stand_in.gettext = lambda message: message
    stand_in.ngettext = lambda singular, plural, n: singular if n == 1 else plural
    sys.modules["gettext"] = stand_in
    try:
        import argparse
    finally:
        del sys.modules["gettext"]
    return argparse


argparse = _without_gettext()
