"""Campaigns: parameter sweeps over the trace generator and the conformance
suite, at paper scale, on a local process pool or a Dask cluster.

- :mod:`.spec`     the TOML campaign file: schema, validation, grid expansion to cells
- :mod:`.tasks`    what runs on one cell: ``run_cell(cell) -> {column: scalar}``
- :mod:`.backends` where cells run: local process pool, Dask distributed
- :mod:`.results`  the streaming, resumable CSV results table
- :mod:`.runner`   the loop tying them together
- :mod:`.stats`    per-cell means with t intervals, seed-matched paired comparisons
- :mod:`.plots`    PNG figures of a report
- :mod:`.calibration` the calibrated link-model profile campaigns use
- ``examples/``    built-in campaign files

Heavy dependencies (scipy, matplotlib, distributed) are imported where used,
so ``v2v --help`` stays fast.  See ``spec/campaigns.md``.
"""

from __future__ import annotations
