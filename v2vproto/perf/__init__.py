"""Performance helpers: spreading independent work over all cores.

The benchmark itself is :mod:`v2vproto.bench` (``v2v bench``).
"""

from __future__ import annotations

from .parallel import default_workers, replay_parallel, run_cases_parallel

__all__ = ["default_workers", "replay_parallel", "run_cases_parallel"]
