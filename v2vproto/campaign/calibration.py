"""Link-model profiles a campaign can name (``campaign.link``).

- ``default``: :class:`~v2vproto.traces.LinkModel` as the traces package
  defines it;
- ``calibrated``: the structure (the class jitter read as a half-width, a
  Gamma queue whose mean grows with the class latency, a density-independent
  loss floor) and the parameters that ``tools/calibrate_link.py`` fitted to
  the communication envelope the paper reports (spec/link-model.md says why
  this structure; the measured-versus-paper table is in the README).  The
  values below are that script's output, written by
  ``python tools/calibrate_link.py --write``; the impairment class is set per
  cell.

:func:`link_model` turns a profile name into its model (campaign cells and
``v2v trace generate --link`` both use it); :func:`cell_link_model` sets the
impairment class, and :func:`link_fingerprint` names a model's values, so a
results row says which values it ran with, not only the profile's name
[CMP-006].
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, replace
from typing import Any

__all__ = ["CALIBRATED", "PROFILES", "cell_link_model", "current_link_fingerprint", "link_fingerprint", "link_model"]

# BEGIN CALIBRATED (written by tools/calibrate_link.py --write; do not edit by hand)
CALIBRATED: dict[str, Any] = {
    'jitter_reading': 'half-width',
    'congestion_half_density': 198.1,
    'congestion_exponent': 2.49,
    'floor_loss': 0.1138,
    'queue_max_ms': 39.81,
    'queue_scale_density': 86.47,
    'queue_shape': 2.863,
    'queue_class_exponent': 0.2741,
}
# END CALIBRATED

PROFILES = ("calibrated", "default")


def link_model(profile: str) -> Any:
    """The :class:`~v2vproto.traces.LinkModel` of a profile (impairment N0)."""
    from ..traces import LinkModel

    if profile == "default":
        return LinkModel()
    if profile == "calibrated":
        return LinkModel(**CALIBRATED)
    raise ValueError(f"unknown link profile {profile!r}; expected one of {', '.join(PROFILES)}")


def cell_link_model(profile: str, impairment: str) -> Any:
    """The model a campaign cell runs: the profile's, with the impairment
    class called ``impairment`` (N0..N3)."""
    from ..traces import impairment_class

    return replace(link_model(profile), impairment=impairment_class(impairment))


def link_fingerprint(model: Any) -> str:
    """A short hash of every parameter of a :class:`~v2vproto.traces.LinkModel`
    (the impairment class's values included): the first 10 hex digits of the
    SHA-256 of its fields as canonical JSON (sorted keys, no spaces) [CMP-006].

    Every field counts, also a structure parameter at its default, so a change
    of a default changes the fingerprint too.
    """
    blob = json.dumps(asdict(model), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:10]


def current_link_fingerprint(profile: str, impairment: str) -> str | None:
    """The fingerprint a cell of this profile and impairment class has in this
    toolkit, or None when either name is unknown here."""
    try:
        return link_fingerprint(cell_link_model(profile, impairment))
    except ValueError:
        return None
