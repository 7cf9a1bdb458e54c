"""Which of the package's modules run compiled, and ``V2V_PURE=1`` to run none.

A compiled wheel (``hatch_build.py``: ``pip install .`` where a C compiler
and the Python headers are found) ships the receive
path's modules twice: the ``.py`` source (the reference) and a Cython
extension built from that same source, which Python's import system prefers.
With ``V2V_PURE=1`` in the environment, ``import v2vproto`` puts a finder
first on ``sys.meta_path`` that loads every ``v2vproto`` module from its
``.py`` instead, so the same installation runs the pure-Python reference
(the differential test, a mutation run, a bug hunt).  In a checkout, an
editable install or a pure wheel there is nothing compiled, and both are the
same thing.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

__all__ = ["PURE", "compiled_modules", "install"]

#: V2V_PURE=1: the .py sources run even where compiled modules are installed.
PURE = os.environ.get("V2V_PURE", "") == "1"

_PACKAGE = "v2vproto"


class _SourceFirst:
    """A meta-path finder: a v2vproto module that has a compiled extension
    beside its ``.py`` is loaded from the ``.py``."""

    def find_spec(self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None) -> Any:
        if not fullname.startswith(_PACKAGE + ".") or path is None:
            return None
        leaf = fullname.rpartition(".")[2]
        for entry in path:
            source = Path(entry) / f"{leaf}.py"
            if source.is_file() and any((Path(entry) / f"{leaf}{suffix}").exists() for suffix in importlib.machinery.EXTENSION_SUFFIXES):
                return importlib.util.spec_from_file_location(fullname, source)
        return None


def install() -> None:
    """Load v2vproto modules from their sources from now on (idempotent)."""
    if not any(isinstance(f, _SourceFirst) for f in sys.meta_path):
        sys.meta_path.insert(0, _SourceFirst())


def compiled_modules() -> list[str]:
    """The v2vproto modules imported so far that run compiled (extension files)."""
    suffixes = tuple(importlib.machinery.EXTENSION_SUFFIXES)
    return sorted(
        name
        for name, module in list(sys.modules.items())
        if (name == _PACKAGE or name.startswith(_PACKAGE + ".")) and str(getattr(module, "__file__", "") or "").endswith(suffixes)
    )


def extension_beside(module: str) -> bool:
    """Whether ``module`` (a v2vproto module name) would be imported from a
    compiled extension: the installation ships one for it and V2V_PURE is not
    set.  Nothing is imported to find out."""
    if PURE:
        return False
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return False
    origin = str(getattr(spec, "origin", "") or "")
    return origin.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES))
