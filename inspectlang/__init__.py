"""inspectlang: learn an inspection robot's route from demonstrations, write it as a
small checked program, and run it with learned controllers.

The public API is imported lazily so that `inspectlang fmt` and `check` start fast
(torch, pymunk and matplotlib load only when a name that needs them is used).
"""

from __future__ import annotations

import importlib
import sys
import types

__version__ = "0.1.0"

# public name -> module that defines it
_API = {
    "parse": "inspectlang.language.parser",
    "pretty": "inspectlang.language.printer",
    "expand": "inspectlang.language.expand",
    "size": "inspectlang.language.size",
    "induce": "inspectlang.inducer",
    "Library": "inspectlang.library",
    "check": "inspectlang.checker",
    "check_files": "inspectlang.checker",
    "Diagnostic": "inspectlang.errors",
    "Rig": "inspectlang.sim.rig",
    "Simulator": "inspectlang.sim.physics",
    "Demonstration": "inspectlang.sim.demo",
    "record_demo": "inspectlang.sim.operator",
    "infer": "inspectlang.inference.build",
    "run": "inspectlang.interpreter",
    "RunResult": "inspectlang.interpreter",
    "explain": "inspectlang.explain",
    "counterfactual": "inspectlang.explain",
}

__all__ = sorted(_API) + ["__version__"]


def __getattr__(name: str):
    if name in _API:
        value = getattr(importlib.import_module(_API[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'inspectlang' has no attribute {name!r}")


def __dir__():
    return __all__


class _Package(types.ModuleType):
    """The package itself. Importing the module ``inspectlang.explain`` (which the run's
    fault explanations do) would set ``inspectlang.explain`` to that module, and a user's
    ``inspectlang.explain(model, ...)`` would then fail as "module not callable": an API
    name is never replaced by a module (which stays in ``sys.modules``)."""

    def __setattr__(self, name, value):
        if name in _API and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
