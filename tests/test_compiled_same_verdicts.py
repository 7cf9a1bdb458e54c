"""The compiled receive path (``V2V_COMPILE=1``, hatch_build.py) gives every
verdict and table the pure-Python reference gives: the whole conformance
catalog (every request and answer), the fuzz corpus (station steps with the
tables after each, decode targets) and seeded mutants of the corpus frames
(tools/verdict_transcript.py), run once as installed and once with
``V2V_PURE=1``.

On a compiled installation the two runs are the installed package as it is
and with ``V2V_PURE=1``.  In a checkout or a plain install (CI's) the test
first builds the compiled wheel itself (``V2V_COMPILE=1 pip wheel``, Cython
fetched as a build dependency, about two minutes on the 2-core machine),
unpacks it and runs both transcripts on it; it is skipped only when this
machine cannot compile (no Cython from the package index, no C compiler, no
Python headers), which the build's warning says.  The switch itself is
tested always."""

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
    import importlib.machinery
    import importlib.util

    found = []
    for name in ("v2vproto.station.checks", "v2vproto.station.station", "v2vproto.security.envelope", "v2vproto.codec"):
        spec = importlib.util.find_spec(name)
        if spec is not None and str(spec.origin).endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES)):
            found.append(name)
    return found


def _transcript(tmp_path: Path, pure: bool, site: Path | None = None) -> dict:
    out = tmp_path / ("pure.json" if pure else "installed.json")
    env = {k: v for k, v in os.environ.items() if k != "V2V_PURE"}
    if pure:
        env["V2V_PURE"] = "1"
    if site is not None:
        env["PYTHONPATH"] = str(site) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    subprocess.run([sys.executable, str(TOOL), str(out)], check=True, env=env, cwd=tmp_path, timeout=900)
    return json.loads(out.read_text(encoding="utf-8"))


def _build_compiled(tmp_path: Path) -> Path:
    """The compiled wheel of this checkout, unpacked (a directory for PYTHONPATH)."""
    wheels = tmp_path / "wheels"
    env = {**os.environ, "V2V_COMPILE": "1"}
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
        site = _build_compiled(tmp_path)
    compiled, pure = _transcript(tmp_path, pure=False, site=site), _transcript(tmp_path, pure=True, site=site)
    assert "v2vproto.station.checks" in compiled.pop("compiled")
    assert pure.pop("compiled") == []
    assert len(pure["catalog"]) >= 300 and len(pure["mutants"]) > 1000
    for part in pure:
        assert compiled[part] == pure[part], part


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
