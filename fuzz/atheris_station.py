"""Coverage-guided fuzzing of the reference station's receive side with
atheris (libFuzzer).  Not run in CI; atheris is not a dependency.  See
fuzz/README.md::

    pip install atheris
    python fuzz/atheris_station.py --seeds /tmp/v2v-station    # write seeds
    python fuzz/atheris_station.py /tmp/v2v-station -max_total_time=600
    python fuzz/atheris_station.py --replay crash-...            # without atheris

One input is a short session: the first octet selects the station
(bit 0: authentication off, bit 1: a second, valid frame is delivered
first -- so replay, sequence and lifecycle state is reached), the next two
octets are a receive-time offset (ms after the frame's generation, signed),
the rest is the frame.  Invariants (fuzz/test_station_verdicts.py):
``receive`` returns a well-formed verdict that is not its internal-error
safety net; with authentication on, an accepted frame's signed octets and
signer are those of a frame the PKI signed (one of the seeds, or the
primer).  A violation raises, and libFuzzer writes ``crash-<sha1>``;
``--to-case crash-... NAME`` turns it into fuzz/corpus/station/NAME.json
(class ``any``, the expected class to be set by hand once understood).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

HERE = Path(__file__).resolve().parent


def _seeds() -> list[bytes]:
    """Valid frames of fuzz/station_env.py's PKI, and the corpus's frames."""
    from fuzz.station_env import MS, T0, factory

    f = factory()
    out = [
        f.beacon(1002, at=T0, seq=5),
        f.beacon(1003, at=T0, seq=9, signer="certificate"),
        f.coordination("propose", sender=1001, participants=(1001, 1002), txid=3, at=T0, seq=1, window=(T0 // MS, T0 // MS + 3000)),
        f.coordination("commit", sender=1002, initiator=1001, participants=(1001, 1002), txid=3, at=T0 + 100 * MS, seq=1, window=(T0 // MS, T0 // MS + 3000)),
    ]
    for path in sorted((HERE / "corpus" / "station").glob("*.json")):
        out += [bytes.fromhex(s["frame"]) for s in json.loads(path.read_text())["steps"]]
    return out


def _primer() -> bytes:
    from fuzz.station_env import MS, T0, factory

    return factory().coordination("propose", sender=1001, participants=(1001, 1002), txid=3, at=T0, seq=1, window=(T0 // MS, T0 // MS + 3000))


def _genuine() -> set[tuple[bytes, bytes | None]]:
    from fuzz.station_env import signed_part

    return {sp[:2] for sp in (signed_part(s) for s in [*_seeds(), _primer()]) if sp is not None}


def session(raw: bytes) -> tuple[bool, bool, int, bytes]:
    """(authenticate, primed, receive-time offset µs, frame) of one input."""
    if len(raw) < 3:
        return True, False, 0, raw
    offset_ms = int.from_bytes(raw[1:3], "big", signed=True)
    return not raw[0] & 1, bool(raw[0] & 2), offset_ms * 1000, raw[3:]


def encode_session(frame: bytes, *, authenticate: bool = True, primed: bool = False, offset_ms: int = 0) -> bytes:
    return bytes([(0 if authenticate else 1) | (2 if primed else 0)]) + offset_ms.to_bytes(2, "big", signed=True) + frame


def _write_seeds(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for i, frame in enumerate(_seeds()):
        for flags in ((True, False), (True, True), (False, False)):
            (folder / f"seed-{i:02d}-{int(flags[0])}{int(flags[1])}").write_bytes(encode_session(frame, authenticate=flags[0], primed=flags[1]))
    print(f"wrote {len(list(folder.iterdir()))} seeds to {folder}")


def _to_case(crash: Path, name: str) -> None:
    from fuzz.station_env import T0

    auth, primed, offset, frame = session(crash.read_bytes())
    gen = _generation_time(frame)
    now = (gen if gen is not None else T0) + offset
    steps = ([{"time": T0, "frame": _primer().hex(), "expect": "any"}] if primed else []) + [{"time": now, "frame": frame.hex(), "expect": "any"}]
    out = HERE / "corpus" / "station" / f"any-{name}.json"
    out.write_text(json.dumps({"description": f"found by atheris_station ({crash.name})", "config": {"authenticate": auth} if not auth else {}, "steps": steps}, indent=1) + "\n")
    print(f"wrote {out}; rename to accept-/degrade-/reject- and set the expectation once understood")


def _generation_time(frame: bytes) -> int | None:
    from v2vproto.security.envelope import parse_envelope

    try:
        return parse_envelope(frame).generation_time
    except Exception:  # noqa: BLE001 - garbage has no generation time
        return None


_STATE: dict[str, object] = {}


def test_one_input(raw: bytes) -> None:
    """One session; raises on a broken invariant."""
    from fuzz.station_env import T0, make_station, signed_part
    from fuzz.test_station_verdicts import check_verdict

    if not _STATE:
        _STATE.update(genuine=_genuine(), primer=_primer())
    auth, primed, offset, frame = session(raw)
    station = make_station(authenticate=auth)
    if primed:
        check_verdict(station.receive(_STATE["primer"], T0), authenticate=auth)  # type: ignore[arg-type]
    gen = _generation_time(frame)
    now = max((gen if gen is not None else T0) + offset, 0)
    v = check_verdict(station.receive(frame, now), authenticate=auth)
    if auth and v.accepted:
        sp = signed_part(frame)
        if sp is None or sp[:2] not in _STATE["genuine"]:  # type: ignore[operator]
            raise AssertionError(f"accepted a frame whose signed octets no PKI signed: {frame.hex()}")


def main() -> None:
    if len(sys.argv) >= 3 and sys.argv[1] == "--seeds":
        _write_seeds(Path(sys.argv[2]))
        return
    if len(sys.argv) >= 4 and sys.argv[1] == "--to-case":
        _to_case(Path(sys.argv[2]), sys.argv[3])
        return
    if len(sys.argv) >= 3 and sys.argv[1] == "--replay":  # without atheris: run inputs once
        paths = [p for a in sys.argv[2:] for p in (sorted(Path(a).iterdir()) if Path(a).is_dir() else [Path(a)])]
        for path in paths:
            test_one_input(path.read_bytes())
        print(f"{len(paths)} inputs, no invariant broken")
        return
    try:
        import atheris
    except ImportError:  # pragma: no cover - depends on the environment
        sys.exit(
            "fuzz/atheris_station.py needs atheris (coverage-guided fuzzing), which is not a v2vproto "
            "dependency: pip install atheris   (then see fuzz/README.md)"
        )
    with atheris.instrument_imports(include=["v2vproto"]):
        import v2vproto.security  # noqa: F401  (instrumented before first use)
        import v2vproto.station  # noqa: F401
    atheris.Setup(sys.argv, test_one_input)
    atheris.Fuzz()


if __name__ == "__main__":
    main()
