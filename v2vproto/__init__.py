"""v2vproto: intent-first aerial V2V tactical coordination, specified and tested.

The package holds the codec compiled from ``asn1/`` (:mod:`v2vproto.codec`),
example message builders (:mod:`v2vproto.messages`), the spec rule index
(:mod:`v2vproto.spec_rules`) and the ``v2v`` command line (:mod:`v2vproto.cli`).
Submodules are imported on demand so that ``import v2vproto`` stays cheap.
An installation built where a C compiler is found runs the receive path
compiled (``hatch_build.py``); ``V2V_PURE=1`` runs its ``.py`` sources instead
(:mod:`v2vproto._pure`).
"""

from __future__ import annotations

from . import _pure

if _pure.PURE:  # V2V_PURE=1: the .py sources, even where compiled modules are installed
    _pure.install()

__version__ = "0.1.0"

__all__ = ["__version__"]
