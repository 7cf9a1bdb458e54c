"""pytest setup for ``fuzz/``: the Hypothesis profile (see fuzz/profiles.py)."""

from __future__ import annotations

from fuzz.profiles import register

PROFILE = register()


def pytest_report_header(config: object) -> str:
    return f"v2vproto fuzz profile: {PROFILE} (set V2V_FUZZ_PROFILE=ci|dev|long)"
