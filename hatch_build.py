"""Optional compiled receive path (issue 17): a hatchling build hook.

A plain ``pip install .`` builds the pure-Python wheel, as always: no
compiler, no Cython.  With ``V2V_COMPILE=1`` in the environment the wheel
build also compiles the receive path's modules (:data:`COMPILED`) with Cython
from the very same ``.py`` sources, unchanged ("pure Python mode", every
annotation ignored, so the compiled module has the Python semantics of its
source), and ships each extension beside its ``.py``.  Python then imports the
extension; ``V2V_PURE=1`` at run time makes it import the ``.py`` again
(:mod:`v2vproto._pure`).  When Cython or the compiler fails, the build warns
and goes on pure-Python.

    V2V_COMPILE=1 pip install .            # Cython and setuptools come as build dependencies

The pure-Python code stays the reference: ``tests/test_compiled_same_verdicts.py``
compares every verdict and table of the conformance catalog and the fuzz
corpus between the two (building the compiled wheel itself when the
installed package is pure).
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

#: The modules a received frame runs through, compiled when V2V_COMPILE=1.
COMPILED = (
    "v2vproto/_frozen.py",
    "v2vproto/codec.py",
    "v2vproto/semantics.py",
    "v2vproto/security/_coer.py",
    "v2vproto/security/certificates.py",
    "v2vproto/security/crypto.py",
    "v2vproto/security/envelope.py",
    "v2vproto/security/trust.py",
    "v2vproto/station/checks.py",
    "v2vproto/station/degrade.py",
    "v2vproto/station/neighbors.py",
    "v2vproto/station/peek.py",
    "v2vproto/station/replay.py",
    "v2vproto/station/sequence.py",
    "v2vproto/station/station.py",
    "v2vproto/station/verdict.py",
    "v2vproto/perf/verify_memo.py",
)


def _wanted() -> bool:
    return os.environ.get("V2V_COMPILE", "") == "1"


class CompiledReceivePath(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def dependencies(self) -> list[str]:
        return ["cython>=3.0", "setuptools>=61"] if _wanted() else []

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        if self.target_name != "wheel" or version == "editable" or not _wanted():
            return
        work = Path(tempfile.mkdtemp(prefix="v2v-compile-"))
        try:
            built = _compile(Path(self.root), work)
        except Exception as exc:  # no Cython, no compiler, a Cython error: the pure wheel
            print(f"V2V_COMPILE: not compiled ({type(exc).__name__}: {exc}); building the pure-Python wheel", file=sys.stderr)
            shutil.rmtree(work, ignore_errors=True)
            return
        self._work = work
        for path, relative in built:
            build_data["force_include"][str(path)] = relative
        build_data["pure_python"] = False
        build_data["infer_tag"] = True

    def finalize(self, version: str, build_data: dict[str, Any], artifact_path: str) -> None:
        work = getattr(self, "_work", None)
        if work is not None:
            shutil.rmtree(work, ignore_errors=True)


def _compile(root: Path, work: Path) -> list[tuple[Path, str]]:
    """Cythonize and build :data:`COMPILED` in ``work``: (extension file, its path in the wheel)."""
    from Cython.Build import cythonize
    from setuptools import Distribution, Extension
    from setuptools.command.build_ext import build_ext

    src = work / "src"
    extensions = []
    for relative in COMPILED:
        target = src / relative
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(root / relative, target)
        name = relative[: -len(".py")].replace("/", ".")
        extensions.append(Extension(name, [str(target)]))
    directives = {"language_level": 3, "binding": True, "annotation_typing": False, "embedsignature": True}
    cwd = os.getcwd()
    os.chdir(src)  # module names follow the package folders
    try:
        modules = cythonize(extensions, compiler_directives=directives, quiet=True, nthreads=0)
        dist = Distribution({"name": "v2vproto-compiled", "ext_modules": modules})
        cmd = build_ext(dist)
        cmd.build_lib = str(work / "lib")
        cmd.build_temp = str(work / "tmp")
        cmd.ensure_finalized()
        cmd.run()
        outputs = [Path(p) for p in cmd.get_outputs()]
    finally:
        os.chdir(cwd)
    lib = work / "lib"
    return [(p, p.relative_to(lib).as_posix()) for p in outputs]
