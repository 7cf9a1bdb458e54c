"""Every verdict and table the reference gives on the conformance catalog and
the fuzz corpus, as JSON: what must not change when the receive path runs
compiled (issue 17; ``tests/test_compiled_same_verdicts.py``).

    python tools/verdict_transcript.py out.json          # as installed
    V2V_PURE=1 python tools/verdict_transcript.py pure.json   # the .py sources

The transcript holds, for each conformance case, every request the runner
sent to the in-process reference IUT and its answer (verdicts, events,
neighbor and transaction tables, emitted frames), and for each case of
``fuzz/corpus/station`` every step's verdict and the station's neighbor,
transaction and hazard tables after it; each decode target's answer on its
corpus files; and the verdicts on seeded mutants of the station corpus frames.  ``compiled`` lists the v2vproto
modules that ran compiled (empty in a checkout, an editable install or a pure wheel).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def _plain(value: Any) -> Any:
    """A JSON-ready form of verdicts, events and table entries (enums by name, bytes as hex)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {"type": type(value).__name__, **{f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}}
    if isinstance(value, dict):
        return {str(_plain(k)): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        items = [_plain(v) for v in value]
        return sorted(items, key=repr) if isinstance(value, (set, frozenset)) else items
    if isinstance(value, (bytes, bytearray)):
        return bytes(value).hex()
    if hasattr(value, "name") and hasattr(value, "value") and type(value).__module__.startswith("v2vproto"):
        return f"{type(value).__name__}.{value.name}"
    return value


def catalog_transcript() -> list[dict[str, Any]]:
    from conformance.adapter import LocalIut
    from conformance.cases import catalog, configure_for, tx_checker
    from conformance.iut import ReferenceIut
    from conformance.runner import run_cases

    exchanges: list[Any] = []

    class Recording(ReferenceIut):
        def handle(self, request: dict[str, Any]) -> dict[str, Any]:
            response = super().handle(request)
            exchanges.append([request, response])
            return response

    out = []
    for case in catalog():
        exchanges.clear()
        run = run_cases([case], LocalIut(Recording), configure=configure_for, tx_checker=tx_checker, strict=True)
        result = run.results[0]
        out.append({"case": case.id, "verdict": result.verdict.value, "exchanges": json.loads(json.dumps(exchanges, default=str))})
    return out


def corpus_transcript() -> list[dict[str, Any]]:
    sys.path.append(str(ROOT))  # after the installed packages: a compiled v2vproto on PYTHONPATH wins
    from fuzz.station_env import make_station

    out = []
    for path in sorted((ROOT / "fuzz" / "corpus" / "station").glob("*.json")):
        case = json.loads(path.read_text(encoding="utf-8"))
        station = make_station(**case.get("config", {}))
        steps = []
        for step in case["steps"]:
            verdict = station.receive(bytes.fromhex(step["frame"]), step["time"])
            steps.append(
                {
                    "verdict": _plain(verdict),
                    "neighbors": _plain(station.neighbors()),
                    "transactions": _plain(station.transactions()),
                    "hazards": _plain(station.hazards()),
                    "memory": station.memory(),
                    "verifies": station.verify_count,
                }
            )
        out.append({"case": path.name, "steps": steps})
    return out


def decode_transcript() -> list[dict[str, Any]]:
    """Each decode target's answer on its corpus files: the value, or the error and its text."""
    sys.path.append(str(ROOT))  # after the installed packages: a compiled v2vproto on PYTHONPATH wins
    from fuzz.targets import CORPUS, decode_targets
    from v2vproto.codec import DecodeError

    targets = decode_targets()
    out = []
    for folder in sorted(p for p in CORPUS.iterdir() if p.is_dir() and p.name in targets):
        for path in sorted(folder.iterdir()):
            try:
                answer: Any = {"value": _plain(targets[folder.name](path.read_bytes()))}
            except DecodeError as exc:
                answer = {"error": type(exc).__name__, "detail": str(exc)}
            out.append({"target": folder.name, "file": path.name, **answer})
    return out


def mutant_transcript(count: int = 3000, seed: int = 17) -> list[dict[str, Any]]:
    """Verdicts on ``count`` seeded mutants (bit flips, cuts, splices) of the
    station corpus frames, each received by one station per corpus case in
    turn, so replay, sequence and belief state carry over as on a radio."""
    import random

    sys.path.append(str(ROOT))  # after the installed packages: a compiled v2vproto on PYTHONPATH wins
    from fuzz.station_env import make_station

    rng = random.Random(seed)
    cases = [json.loads(p.read_text(encoding="utf-8")) for p in sorted((ROOT / "fuzz" / "corpus" / "station").glob("*.json"))]
    steps = [(bytes.fromhex(s["frame"]), s["time"]) for c in cases for s in c["steps"] if s["frame"]]
    station = make_station()
    out = []
    for i in range(count):
        frame, at = steps[rng.randrange(len(steps))]
        data = bytearray(frame)
        how = rng.randrange(4)
        if how == 0 and data:
            bit = rng.randrange(len(data) * 8)
            data[bit // 8] ^= 1 << (bit % 8)
        elif how == 1 and data:
            data = data[: rng.randrange(len(data))]
        elif how == 2:
            other = steps[rng.randrange(len(steps))][0]
            cut = rng.randrange(min(len(data), len(other)) + 1)
            data = data[:cut] + other[cut:]
        at += rng.randrange(-300_000, 300_000)
        out.append(_plain(station.receive(bytes(data), at)))
    out.append({"neighbors": _plain(station.neighbors()), "transactions": _plain(station.transactions()), "memory": station.memory()})
    return out


def transcript() -> dict[str, Any]:
    from v2vproto._pure import compiled_modules

    result = {"catalog": catalog_transcript(), "corpus": corpus_transcript(), "decode": decode_transcript(), "mutants": mutant_transcript()}
    result["compiled"] = compiled_modules()
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("output", help="the JSON file to write (- for standard output)")
    args = parser.parse_args(argv)
    text = json.dumps(transcript(), indent=1, sort_keys=True)
    if args.output == "-":
        print(text)
    else:
        tmp = Path(args.output + ".tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(args.output)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
