"""Shared helpers for the conformance tests: how to start the reference IUT
(and the runner) as subprocesses without the installed console script."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def env() -> dict[str, str]:
    """The environment for subprocesses: the checkout importable from anywhere."""
    e = dict(os.environ)
    e["PYTHONPATH"] = str(ROOT) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    return e


def iut_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "v2vproto.cli", "iut", *args]


def iut_command_text(*args: str) -> str:
    import shlex

    return " ".join(shlex.quote(a) for a in iut_command(*args))


def v2v(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "v2vproto.cli", *args], capture_output=True, text=True, env=env(), timeout=timeout, cwd=ROOT)
