"""The compiled receive path (issues 14 and 17): a hatchling build hook.

``pip install .`` compiles the receive path's modules (:data:`COMPILED`) with
Cython when the machine can: a C compiler and the Python headers are there.
Each module is compiled from the very same ``.py`` source, unchanged ("pure
Python mode", every annotation ignored, so the compiled module has the
Python semantics of its source), and ships beside its ``.py``.  Python then
imports the extension; ``V2V_PURE=1`` at run time makes it import the
``.py`` again (:mod:`v2vproto._pure`).  Where there is no compiler, or Cython
or the compiler fails, the build says so and goes on pure-Python: the same
package, slower.  ``V2V_COMPILE`` chooses explicitly:

    pip install .                          # compiled if a compiler and Python.h are found
    V2V_COMPILE=0 pip install .            # pure Python, no compiler, no Cython
    V2V_COMPILE=1 pip install .            # compile (warns and falls back when it cannot)

An editable install (``pip install -e .``) never compiles: its ``.py``
files are what runs, as a developer edits them.  Cython, setuptools,
asn1tools and diskcache are build dependencies only when a compile is
attempted (the last two write out the UPER fast path's generated code, which
is compiled too: ``v2vproto._fastuper_built``).

The pure-Python code stays the reference: ``tests/test_compiled_same_verdicts.py``
compares every verdict and table of the conformance catalog and the fuzz
corpus between the two (building the compiled wheel itself when the
installed package is pure).
"""

from __future__ import annotations

import os
import shutil
import sys
import sysconfig
import tempfile
from pathlib import Path
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

#: The modules a received frame runs through, compiled unless V2V_COMPILE=0 (or no compiler).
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


def _can_compile() -> str | None:
    """None when this machine has what a compile needs, else what it lacks."""
    cc = (os.environ.get("CC") or sysconfig.get_config_var("CC") or "cc").split()
    if not cc or shutil.which(cc[0]) is None:
        return f"no C compiler ({' '.join(cc) or 'cc'} not found)"
    include = sysconfig.get_paths().get("include") or ""
    if not os.path.exists(os.path.join(include, "Python.h")):
        return f"no Python headers ({include}/Python.h not found; Debian: python3-dev)"
    return None


def _wanted(say: bool = False) -> bool:
    """Whether this build compiles: V2V_COMPILE=1 yes, =0 no, unset when it can
    (``say``: print why not when it cannot)."""
    choice = os.environ.get("V2V_COMPILE", "").strip().lower()
    if choice in ("1", "yes", "true"):
        return True
    if choice in ("0", "no", "false"):
        return False
    lacking = _can_compile()
    if lacking is not None and say:
        print(f"v2vproto: building the pure-Python wheel: {lacking}", file=sys.stderr)
    return lacking is None


class CompiledReceivePath(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def dependencies(self) -> list[str]:
        # asn1tools and diskcache (its compile cache, as at run time): the build
        # writes out the UPER fast path's generated code (_generated_codec)
        return ["cython>=3.0", "setuptools>=61", "asn1tools>=0.166", "diskcache>=5.4"] if _wanted() else []

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        if self.target_name != "wheel" or version == "editable" or not _wanted(say=True):
            return
        work = Path(tempfile.mkdtemp(prefix="v2v-compile-"))
        try:
            built = _compile(Path(self.root), work)
        except Exception as exc:  # no Cython, no compiler, a Cython error: the pure wheel
            print(f"v2vproto: not compiled ({type(exc).__name__}: {exc}); building the pure-Python wheel", file=sys.stderr)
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


def _generated_codec(root: Path, work: Path) -> str:
    """The source of ``v2vproto._fastuper_built``: the fast path's generated
    decoder and encoder of ``V2vPdu``, from this source tree's schema (its
    asn1tools compile cache in ``work``, not the user's)."""
    sys.path.insert(0, str(root))
    cache = os.environ.get("V2V_CACHE_DIR")
    os.environ["V2V_CACHE_DIR"] = str(work / "cache")
    try:
        from v2vproto import _fastuper, codec

        return _fastuper.module_source([codec.application().spec._types["V2vPdu"]])
    finally:
        sys.path.remove(str(root))
        if cache is None:
            os.environ.pop("V2V_CACHE_DIR", None)
        else:
            os.environ["V2V_CACHE_DIR"] = cache
        for name in [m for m in sys.modules if m == "v2vproto" or m.startswith("v2vproto.")]:
            del sys.modules[name]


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
    # the UPER fast path's generated code for the application's PDU, written
    # out and compiled too (v2vproto._fastuper: used only where the code it
    # generates at run time is exactly this); it ships without a .py
    generated = src / "v2vproto" / "_fastuper_built.py"
    generated.write_text(_generated_codec(root, work), encoding="utf-8")
    extensions.append(Extension("v2vproto._fastuper_built", [str(generated)]))
    directives = {"language_level": 3, "binding": True, "annotation_typing": False, "embedsignature": True}
    cwd = os.getcwd()
    os.chdir(src)  # module names follow the package folders
    try:
        jobs = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        modules = cythonize(extensions, compiler_directives=directives, quiet=True, nthreads=jobs if jobs > 1 else 0)
        dist = Distribution({"name": "v2vproto-compiled", "ext_modules": modules})
        cmd = build_ext(dist)
        cmd.parallel = jobs  # the C compiles, one per core
        cmd.build_lib = str(work / "lib")
        cmd.build_temp = str(work / "tmp")
        cmd.ensure_finalized()
        cmd.run()
        outputs = [Path(p) for p in cmd.get_outputs()]
    finally:
        os.chdir(cwd)
    lib = work / "lib"
    return [(p, p.relative_to(lib).as_posix()) for p in outputs]
