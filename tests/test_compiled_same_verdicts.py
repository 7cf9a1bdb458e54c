"""The compiled receive path (hatch_build.py: ``pip install .`` compiles it
where a C compiler and the Python headers are found) gives every verdict and
table the pure-Python reference gives: the whole conformance catalog (every
request and answer), the fuzz corpus (station steps with the tables after
each, decode targets) and seeded mutants of the corpus frames
(tools/verdict_transcript.py), run once as installed and once with
``V2V_PURE=1``.

When the installed package is compiled (CI's, since its machine has a
compiler), the two runs are that installation as it is and with
``V2V_PURE=1``.  Otherwise (an editable install, a machine without a
compiler) the test first builds the wheel itself the way ``pip install .``
does (Cython fetched as a build dependency, about two minutes on the 2-core
machine), unpacks it and runs both transcripts on it; it is skipped only when
this machine cannot compile, which the build says.  The switch, the fallback
to the pure wheel and the mutation tool's own switch to the sources are
tested too."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from v2vproto import _pure

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "tools" / "verdict_transcript.py"


def _installed_compiled() -> list[str]:
    """The COMPILED modules that have an extension file beside their source here."""
    names = ("v2vproto.station.checks", "v2vproto.station.station", "v2vproto.security.envelope", "v2vproto.codec")
    return [name for name in names if _pure.extension_beside(name)]


def _transcript(tmp_path: Path, pure: bool, site: Path | None = None) -> dict:
    out = tmp_path / ("pure.json" if pure else "installed.json")
    env = {k: v for k, v in os.environ.items() if k != "V2V_PURE"}
    if pure:
        env["V2V_PURE"] = "1"
    if site is not None:
        env["PYTHONPATH"] = str(site) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    subprocess.run([sys.executable, str(TOOL), str(out)], check=True, env=env, cwd=tmp_path, timeout=900)
    return json.loads(out.read_text(encoding="utf-8"))


def _installed_compiled_site(tmp_path: Path) -> Path | None:
    """The site directory of the installed v2vproto (not this checkout, which
    the test session imports) when that installation is compiled."""
    code = "import importlib.util as u; s = u.find_spec('v2vproto.station.checks'); print(s.origin if s else '')"
    env = {k: v for k, v in os.environ.items() if k not in ("V2V_PURE", "PYTHONPATH")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)
    origin = Path(done.stdout.strip() or "x.py")
    if done.returncode != 0 or origin.suffix == ".py":
        return None
    return origin.parents[2]  # <site>/v2vproto/station/checks.<ext>


def _build_compiled(tmp_path: Path) -> Path:
    """This checkout's wheel built as ``pip install .`` builds it, unpacked (a
    directory for PYTHONPATH)."""
    wheels = tmp_path / "wheels"
    env = {k: v for k, v in os.environ.items() if k != "V2V_COMPILE"}  # the default: compile when the machine can
    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w", str(wheels)],
        capture_output=True, text=True, env=env, timeout=1200,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    (wheel,) = wheels.glob("v2vproto-*.whl")
    if wheel.name.endswith("-none-any.whl"):  # the build fell back to pure Python and said why
        pytest.skip("this machine cannot compile the receive path: " + done.stderr.strip()[-500:])
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(site)
    return site


@pytest.mark.rule("RCV-001", "RCV-002")
@pytest.mark.slow
def test_compiled_and_pure_give_the_same_verdicts_and_tables(tmp_path: Path) -> None:
    site = None
    if not _installed_compiled() or _pure.PURE:
        site = _installed_compiled_site(tmp_path) or _build_compiled(tmp_path)
    compiled, pure = _transcript(tmp_path, pure=False, site=site), _transcript(tmp_path, pure=True, site=site)
    ran_compiled = compiled.pop("compiled")
    assert "v2vproto.station.checks" in ran_compiled
    # the UPER fast path's generated code, written out and compiled by the build
    assert "v2vproto._fastuper_built" in ran_compiled
    assert pure.pop("compiled") == []
    assert len(pure["catalog"]) >= 300 and len(pure["mutants"]) > 1000
    for part in pure:
        assert compiled[part] == pure[part], part
    # mutation analysis on a compiled installation mutates (and traces) the .py
    # sources: the command starts itself again with V2V_PURE=1 and says so
    env = {k: v for k, v in os.environ.items() if k != "V2V_PURE"}
    if site is not None:
        env["PYTHONPATH"] = str(site)
    listed = subprocess.run(
        [sys.executable, "-m", "v2vproto", "conformance", "mutate", "--list", "--file", "*/degrade.py"],
        capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600,
    )
    assert listed.returncode == 0, listed.stderr[-2000:]
    assert "V2V_PURE=1" in listed.stderr
    assert "degrade.py" in listed.stdout


def test_a_machine_without_a_compiler_builds_the_pure_wheel(tmp_path: Path) -> None:
    """``pip install .`` where no C compiler is found: the pure-Python wheel,
    and the build says why (pip shows it with -v)."""
    env = {k: v for k, v in os.environ.items() if k != "V2V_COMPILE"}
    env["CC"] = "no-such-compiler-v2v"
    done = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-v", "-w", str(tmp_path)],
        capture_output=True, text=True, env=env, timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    (wheel,) = tmp_path.glob("v2vproto-*.whl")
    assert wheel.name.endswith("-py3-none-any.whl")
    assert "no C compiler (no-such-compiler-v2v not found)" in done.stdout + done.stderr


@pytest.mark.rule("RCV-001")
def test_v2v_pure_loads_sources_where_an_extension_sits_beside_them(tmp_path: Path) -> None:
    """The switch, on a stand-in package: an "extension" file beside a module
    makes the finder load the module's .py (without V2V_PURE the extension
    would be tried first)."""
    import importlib.machinery

    pkg = tmp_path / "v2vproto_standin"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "hot.py").write_text("WHERE = 'source'\n")
    (pkg / f"hot{importlib.machinery.EXTENSION_SUFFIXES[0]}").write_bytes(b"not a real extension")
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]);"
        "import v2vproto._pure as p; p._PACKAGE = 'v2vproto_standin'; p.install();"
        "import v2vproto_standin.hot as h; print(h.WHERE, h.__file__.endswith('hot.py'))"
    )
    done = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert done.stdout.split() == ["source", "True"], done.stderr
    # without the finder the bogus extension is what Python tries to load
    code_plain = "import sys; sys.path.insert(0, sys.argv[1]); import v2vproto_standin.hot"
    plain = subprocess.run([sys.executable, "-c", code_plain, str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert plain.returncode != 0 and "ImportError" in plain.stderr


@pytest.mark.rule("RCV-001")
def test_compiled_modules_lists_none_in_a_checkout() -> None:
    if _installed_compiled():
        pytest.skip("a compiled installation")
    import v2vproto.station.checks  # noqa: F401

    assert _pure.compiled_modules() == []
