"""Generated source to an imported module, through an on-disk cache keyed by its hash.

numba's `cache=True` needs each function in a real file, so the source is written (atomically,
never rewritten: numba keys its cache on the file's timestamp) to
`$FUZZYDSL_CACHE_DIR` or `~/.cache/fuzzydsl/numba/<sha256>.py` and imported from there. The
second process that compiles the same model loads the machine code instead of paying the JIT.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import threading
from pathlib import Path
from types import ModuleType

from ...files.atomic import write_text_atomic

_LOADED: dict[Path, ModuleType] = {}
_LOCK = threading.Lock()


def cache_dir() -> Path:
    """Where generated kernels live: $FUZZYDSL_CACHE_DIR, else the user's cache folder."""
    env = os.environ.get("FUZZYDSL_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "fuzzydsl" / "numba"


def source_hash(source: str) -> str:
    """The cache key of a generated module."""
    return hashlib.sha256(source.encode("utf-8")).hexdigest()[:32]


def load_source(source: str) -> ModuleType:
    """The module of `source`, imported from the cache folder (written there if new)."""
    key = source_hash(source)
    path = cache_dir() / f"k_{key}.py"
    with _LOCK:
        hit = _LOADED.get(path)
        if hit is not None:
            return hit
        if not path.exists() or path.read_text(encoding="utf-8") != source:
            write_text_atomic(path, source)
        name = f"_fuzzydsl_kernel_{key}"
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
        _LOADED[path] = module
        return module
