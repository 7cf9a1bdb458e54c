"""Built-in campaign files, shipped inside the package so an installed
``v2v`` finds them: ``v2v campaign example NAME`` prints one and
``v2v campaign run --example NAME`` runs it.

Each file's first comment line is its one-line summary.
"""

from __future__ import annotations

from importlib import resources

__all__ = ["available", "text"]


def _files() -> dict[str, str]:
    root = resources.files(__name__)
    return {
        entry.name[: -len(".toml")]: entry.read_text(encoding="utf-8")
        for entry in sorted(root.iterdir(), key=lambda e: e.name)
        if entry.name.endswith(".toml")
    }


def available() -> dict[str, str]:
    """``{name: one-line summary}`` of the built-in campaigns."""
    out = {}
    for name, body in _files().items():
        first = next((ln for ln in body.splitlines() if ln.startswith("#")), "#")
        out[name] = first.lstrip("#").strip()
    return out


def text(name: str) -> str:
    """The TOML text of the built-in campaign ``name`` (KeyError names the known ones)."""
    files = _files()
    if name not in files:
        raise KeyError(f"unknown example campaign {name!r}; try one of: {', '.join(files)}")
    return files[name]
