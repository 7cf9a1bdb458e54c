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
"""

from __future__ import annotations

from typing import Any

__all__ = ["CALIBRATED", "PROFILES", "link_model"]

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
