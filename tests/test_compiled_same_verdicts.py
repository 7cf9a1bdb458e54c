"""The compiled receive path (``V2V_COMPILE=1``, hatch_build.py) gives every
verdict and table the pure-Python reference gives: the whole conformance
catalog (every request and answer), the fuzz corpus (station steps with the
tables after each, decode targets) and seeded mutants of the corpus frames
(tools/verdict_transcript.py), run once as installed and once with
``V2V_PURE=1``.

In a checkout or a plain install nothing is compiled and the comparison is
skipped (the two runs would be the same code); the switch itself is tested
always."""

from __future__ import annotations

import json
import os
import subprocess
import sys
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


def _transcript(tmp_path: Path, pure: bool) -> dict:
    out = tmp_path / ("pure.json" if pure else "installed.json")
    env = {k: v for k, v in os.environ.items() if k != "V2V_PURE"}
    if pure:
        env["V2V_PURE"] = "1"
    subprocess.run([sys.executable, str(TOOL), str(out)], check=True, env=env, cwd=tmp_path, timeout=600)
    return json.loads(out.read_text(encoding="utf-8"))


@pytest.mark.rule("RCV-001", "RCV-002")
@pytest.mark.slow
def test_compiled_and_pure_give_the_same_verdicts_and_tables(tmp_path: Path) -> None:
    if not _installed_compiled() or _pure.PURE:
        pytest.skip("the installed v2vproto is not compiled (V2V_COMPILE=1 pip install . compiles it)")
    compiled, pure = _transcript(tmp_path, pure=False), _transcript(tmp_path, pure=True)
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
