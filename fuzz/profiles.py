"""Hypothesis profiles and guards shared by every fuzz target.

``fuzz/conftest.py`` registers the profiles; the one named by
``V2V_FUZZ_PROFILE`` (default ``ci``) is selected.  It is applied per test
through :func:`fuzz_settings` rather than loaded globally, so that running
``tests/`` and ``fuzz/`` in one session does not change the Hypothesis
settings of the unit tests in ``tests/``:

* ``ci``   -- bounded and deterministic (``derandomize=True``, no example
  database), small ``max_examples``; the whole ``fuzz/`` run stays well under
  two minutes on two cores.
* ``long`` -- random, many examples, the example database in ``.hypothesis/``
  (failures found are replayed first on the next run); for local or nightly use.

Tests scale their example counts with :func:`examples` rather than hard-coding
numbers, so both profiles apply to them; :func:`hard_timeout` turns a hang in
the code under test into a failure (Hypothesis' ``deadline`` only reports a
slow example after it returns).  The later station-property and lifecycle
state-machine fuzzing reuse both.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from typing import Iterator

from hypothesis import HealthCheck, settings

#: Environment variable selecting the profile.
PROFILE_ENV = "V2V_FUZZ_PROFILE"

#: Example counts per profile; a test asks :func:`examples` for its base count.
_SCALE = {"ci": 1.0, "long": 40.0, "dev": 4.0}

PROFILES = {
    "ci": dict(
        max_examples=20,
        derandomize=True,
        database=None,
        # no per-example wall-clock deadline: on a loaded two-core machine a
        # millisecond example can take seconds, and that is not a bug; a
        # hang still fails, through hard_timeout's bound (issue 16)
        deadline=None,
        print_blob=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    ),
    "dev": dict(
        max_examples=80,
        deadline=2000,
        print_blob=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    ),
    "long": dict(
        max_examples=800,
        deadline=5000,
        print_blob=True,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    ),
}

#: Seconds one example may take before :func:`hard_timeout` fails it:
#: generous (examples take milliseconds) so that a loaded machine does not
#: fail it, and still a failure for a real hang.
HANG_SECONDS = 60


def current_profile() -> str:
    name = os.environ.get(PROFILE_ENV, "ci")
    if name not in PROFILES:
        raise RuntimeError(f"{PROFILE_ENV}={name!r}: unknown fuzz profile (one of {', '.join(PROFILES)})")
    return name


def register() -> str:
    """Register every profile (as ``v2v-<name>``); returns the selected name."""
    for name, kwargs in PROFILES.items():
        settings.register_profile(f"v2v-{name}", **kwargs)
    return current_profile()


def examples(base: int) -> int:
    """``base`` examples in the ci profile, scaled up in the others."""
    return max(1, int(base * _SCALE[current_profile()]))


def fuzz_settings(base_examples: int | None = None, **overrides: object) -> settings:
    """Settings for one fuzz test: the selected profile, ``base_examples``
    scaled by it (see :func:`examples`), and any overrides."""
    name = register()
    parent = settings.get_profile(f"v2v-{name}")
    if base_examples is not None:
        overrides.setdefault("max_examples", examples(base_examples))
    return settings(parent, **overrides)


class Hang(Exception):
    """The code under test did not return within the hard timeout."""


@contextlib.contextmanager
def hard_timeout(seconds: float = HANG_SECONDS, what: str = "call") -> Iterator[None]:
    """Fail (raise :class:`Hang`) if the block runs longer than ``seconds``.

    Uses SIGALRM, so it guards only on the main thread of a POSIX process;
    elsewhere it is a no-op and Hypothesis' deadline is the only guard.
    """
    if not hasattr(signal, "setitimer") or threading.current_thread() is not threading.main_thread():
        yield
        return

    def _alarm(signum: int, frame: object) -> None:
        raise Hang(f"{what} did not return within {seconds} s")

    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
