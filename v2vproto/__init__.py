"""v2vproto: intent-first aerial V2V tactical coordination, specified and tested.

The package holds the codec compiled from ``asn1/`` (:mod:`v2vproto.codec`),
example message builders (:mod:`v2vproto.messages`), the spec rule index
(:mod:`v2vproto.spec_rules`) and the ``v2v`` command line (:mod:`v2vproto.cli`).
Submodules are imported on demand so that ``import v2vproto`` stays cheap.
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
