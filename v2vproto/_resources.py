"""Locate the data the package ships: ASN.1 modules, the spec, vectors.

In a wheel the top-level folders ``asn1/``, ``spec/`` and ``conformance/vectors``
are carried inside the package (see ``[tool.hatch.build]`` in pyproject.toml);
in a source checkout they sit beside the package.  Everything that reads a
shipped file goes through :func:`resource_path`, so both layouts work from any
working directory.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

_PACKAGE_DIR = Path(__file__).resolve().parent


@cache
def resource_path(*parts: str) -> Path:
    """Return the path of a shipped resource, e.g. ``resource_path("asn1")``."""
    for base in (_PACKAGE_DIR / "_data", _PACKAGE_DIR.parent):
        candidate = base.joinpath(*parts)
        if candidate.exists():
            return candidate
    raise FileNotFoundError(
        f"v2vproto resource {'/'.join(parts)!r} is missing from the installation"
    )
