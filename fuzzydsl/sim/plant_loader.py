"""`--plant MODULE:NAME` -> a `Plant`: the user's module imported, the object checked.

MODULE is a `.py` file (or, on the command line only, an importable module name such as
`fuzzydsl.sim.khepera_plant`); NAME is the plant in it, or a class or function that makes
one when called with no arguments. A plant named in a settings file is a file path read
from the model's folder and must lie inside that folder's tree: a settings file never
imports code from elsewhere. Every failure is one line (a FuzzyDslError, exit 2).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path
from types import FunctionType, ModuleType
from typing import Any

from fuzzydsl.lang.diagnostics import Diagnostic, FuzzyDslError, Severity, did_you_mean
from fuzzydsl.sim.plant import Plant, protocol_problem


def _fail(message: str) -> FuzzyDslError:
    return FuzzyDslError([Diagnostic(Severity.ERROR, "plant", message, None)])


def split_spec(spec: str, where: str) -> tuple[str, str]:
    """(MODULE, NAME) of `spec`; `where` names the option or setting in the error."""
    module, colon, name = spec.rpartition(":")
    if not colon or not module or not name.isidentifier():
        raise _fail(f"{where} '{spec}': give MODULE:NAME, a .py file or module and the plant "
                    "in it (e.g. tank_plant.py:plant)")
    return module, name


def is_file_spec(module: str) -> bool:
    """True when MODULE names a file rather than an importable module."""
    return module.endswith(".py") or "/" in module or "\\" in module


def _import_file(path: Path, shown: str) -> ModuleType:
    if not path.is_file():
        raise _fail(f"no plant module '{shown}'")
    # A name of our own per file: two plant files both called plant.py do not collide.
    digest = hashlib.sha1(str(path).encode()).hexdigest()[:12]
    name = f"fuzzydsl_plant_{path.stem}_{digest}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise _fail(f"cannot import plant module '{shown}'")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickling look their module up here
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:  # the user's code (even sys.exit): one line
        del sys.modules[name]
        raise _fail(f"plant module '{shown}' raised {type(exc).__name__} on import: "
                    f"{exc}") from None
    return module


def _import_name(module: str) -> ModuleType:
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is not None and module.startswith(exc.name):
            raise _fail(f"no plant module '{module}' (a .py file, or a module on the "
                        "Python path)") from None
        raise _fail(f"plant module '{module}' raised ModuleNotFoundError on import: "
                    f"{exc}") from None
    except (Exception, SystemExit) as exc:
        raise _fail(f"plant module '{module}' raised {type(exc).__name__} on import: "
                    f"{exc}") from None


def _plant_in(module: ModuleType, name: str, shown: str) -> Plant:
    if not hasattr(module, name):
        names = [n for n in vars(module) if not n.startswith("_")]
        hint = did_you_mean(name, names)
        raise _fail(f"plant module '{shown}' has no '{name}'" + (f"; {hint}" if hint else ""))
    obj: Any = getattr(module, name)
    if isinstance(obj, type | FunctionType):  # a class or factory: the plant it makes
        try:
            obj = obj()
        except (Exception, SystemExit) as exc:
            raise _fail(f"'{shown}:{name}' raised {type(exc).__name__} when called: "
                        f"{exc}") from None
    problem = protocol_problem(obj)
    if problem is not None:
        raise _fail(f"'{shown}:{name}' is not a plant: {problem} (see docs/plants.md)")
    return obj


def load_plant(spec: str, *, where: str = "--plant", confine_to: str | Path | None = None
               ) -> Plant:
    """The plant `spec` names. With `confine_to` (a settings file's model folder), MODULE
    must be a .py file inside that folder's tree, resolved relative to it."""
    module, name = split_spec(spec, where)
    if confine_to is not None:
        root = Path(confine_to).resolve()
        if not is_file_spec(module):
            raise _fail(f"{where} '{spec}': a settings file names its plant by a .py file "
                        "inside the model's folder")
        path = (root / module).resolve()
        if not path.is_relative_to(root):
            raise _fail(f"{where} '{spec}': {module} lies outside the model's folder "
                        f"'{confine_to}'; a settings file imports plants from there only")
        return _plant_in(_import_file(path, module), name, module)
    if is_file_spec(module):
        return _plant_in(_import_file(Path(module).resolve(), module), name, module)
    return _plant_in(_import_name(module), name, module)
