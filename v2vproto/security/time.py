"""The 1609.2 time base: Time64, Time32 and TimestampMs [TIM-001]..[TIM-004].

* ``Time64``: TAI microseconds since 2004-01-01T00:00:00 UTC (the epoch);
* ``Time32``: TAI seconds since the same epoch;
* the application's ``TimestampMs``: TAI milliseconds since the same epoch,
  i.e. ``Time64 // 1000``.

"TAI seconds since the epoch" counts every SI second that elapsed, leap
seconds included, so a 1609.2 time is ahead of the naive UTC difference by the
number of leap seconds inserted since 2004.  That count lives in one place,
:data:`LEAP_SECONDS`, and every conversion goes through :func:`leap_seconds_before`
and :func:`_leaps_before_tai`.
"""

from __future__ import annotations

import bisect
import time as _time
from datetime import datetime, timezone

__all__ = [
    "EPOCH_UNIX",
    "LEAP_SECONDS",
    "iso_to_time64",
    "leap_seconds_before",
    "ms_to_time64",
    "now_time64",
    "time32_to_time64",
    "time32_to_unix",
    "time64_to_iso",
    "time64_to_ms",
    "time64_to_time32",
    "time64_to_unix",
    "unix_to_time32",
    "unix_to_time64",
]

#: 2004-01-01T00:00:00 UTC as a Unix time (seconds).
EPOCH_UNIX = 1_072_915_200

#: Leap seconds inserted since the epoch: the Unix time (UTC) of the first
#: second after each inserted 23:59:60.  TAI-UTC was 32 s at the epoch and is
#: 32 + len(LEAP_SECONDS) after the last entry.  The ONLY leap-second table in
#: v2vproto [TIM-002]; append when IERS announces one.
LEAP_SECONDS: tuple[int, ...] = (
    1_136_073_600,  # 2006-01-01 (after 2005-12-31T23:59:60)
    1_230_768_000,  # 2009-01-01 (after 2008-12-31T23:59:60)
    1_341_100_800,  # 2012-07-01 (after 2012-06-30T23:59:60)
    1_435_708_800,  # 2015-07-01 (after 2015-06-30T23:59:60)
    1_483_228_800,  # 2017-01-01 (after 2016-12-31T23:59:60)
)

# The same instants on the TAI-since-epoch scale (seconds), for the inverse.
_LEAPS_TAI: tuple[int, ...] = tuple(u - EPOCH_UNIX + i + 1 for i, u in enumerate(LEAP_SECONDS))


def leap_seconds_before(unix_seconds: float) -> int:
    """Leap seconds inserted between the epoch and the Unix time given."""
    return bisect.bisect_right(LEAP_SECONDS, unix_seconds)


def _leaps_before_tai(tai_seconds: float) -> int:
    return bisect.bisect_right(_LEAPS_TAI, tai_seconds)


def unix_to_time64(unix_seconds: float) -> int:
    """Time64 (µs) for a Unix time in seconds (float or int)."""
    if unix_seconds < EPOCH_UNIX:
        raise ValueError("time before the 1609.2 epoch (2004-01-01)")
    whole = int(unix_seconds)
    frac_us = round((unix_seconds - whole) * 1_000_000)
    return (whole - EPOCH_UNIX + leap_seconds_before(whole)) * 1_000_000 + frac_us


def time64_to_unix(time64: int) -> float:
    """Unix time (seconds) of a Time64; an inserted leap second maps onto the
    following Unix second."""
    seconds, micros = divmod(int(time64), 1_000_000)
    return seconds - _leaps_before_tai(seconds) + EPOCH_UNIX + micros / 1_000_000


def unix_to_time32(unix_seconds: float) -> int:
    """Time32 (s) for a Unix time."""
    return unix_to_time64(int(unix_seconds)) // 1_000_000


def time32_to_unix(time32: int) -> int:
    """Unix time (whole seconds) of a Time32."""
    return int(time64_to_unix(int(time32) * 1_000_000))


def time64_to_time32(time64: int) -> int:
    """Time32 containing a Time64 (truncating)."""
    return int(time64) // 1_000_000


def time32_to_time64(time32: int) -> int:
    """Time64 at the start of a Time32 second."""
    return int(time32) * 1_000_000


def time64_to_ms(time64: int) -> int:
    """The application's TimestampMs for a Time64 [TIM-003]."""
    return int(time64) // 1000


def ms_to_time64(timestamp_ms: int) -> int:
    """Time64 of an application TimestampMs [TIM-003]."""
    return int(timestamp_ms) * 1000


def now_time64() -> int:
    """The current Time64 from the system clock (assumed UTC-disciplined)."""
    ns = _time.time_ns()
    whole = ns // 1_000_000_000
    return (whole - EPOCH_UNIX + leap_seconds_before(whole)) * 1_000_000 + (ns // 1000) % 1_000_000


def iso_to_time64(text: str) -> int:
    """Time64 of an ISO 8601 UTC time such as ``2026-03-01T12:00:00Z``."""
    try:
        moment = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError as exc:
        raise ValueError(f"not an ISO 8601 time: {text!r}") from exc
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=timezone.utc)
    ts = moment.timestamp()
    whole = int(ts // 1)
    return unix_to_time64(whole) + moment.microsecond


def time64_to_iso(time64: int) -> str:
    """ISO 8601 UTC text for a Time64 (microsecond precision)."""
    seconds, micros = divmod(int(time64), 1_000_000)
    unix = seconds - _leaps_before_tai(seconds) + EPOCH_UNIX
    moment = datetime.fromtimestamp(unix, tz=timezone.utc).replace(microsecond=micros)
    return moment.isoformat().replace("+00:00", "Z")
