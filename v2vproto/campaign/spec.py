"""Campaign files: the TOML schema, its validation, and grid expansion.

A campaign file names a grid (scenario families x densities x impairment
classes x fault mixes x authentication on/off x seeds) and the task run on
each grid point [CMP-001].  :func:`load_spec` reads and validates one; every
problem is reported as a :class:`CampaignSpecError` naming the key, e.g.
``grid.density[2]: must be a positive number, got -5``.  :meth:`CampaignSpec.cells`
expands the grid into :class:`Cell` values in a fixed order, each with a
stable key that names every parameter of its run [CMP-002], the values of its
link model included [CMP-006]; :func:`run_key` is a key without them.

The format (see ``spec/campaigns.md`` and ``v2vproto/campaign/examples/``)::

    [campaign]
    name = "smoke"
    task = "replay"            # or "conformance"
    duration = 5.0             # seconds of traffic per run
    link = "calibrated"        # link-model profile, see calibration.py

    [grid]
    scenario = ["crossing"]    # scenario families of the trace generator
    density = [50, 100]        # vehicles per km^2
    impairment = ["N0", "N3"]  # impairment classes N0..N3
    fault = ["none"]           # fault mixes
    auth = [true, false]       # authentication on / off (ablation); default [true]
    seeds = 3                  # a count (seeds 0..2) or an explicit list [1, 7, 9]

    [conformance]              # only with task = "conformance"
    iut = ["python", "-m", "v2vproto", "iut"]   # a command: a list, or a string split like a shell
    cases = ["*"]              # case IDs, globs, families or rule IDs (as v2v conformance run -k)
    timeout = 10.0             # seconds per case
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .calibration import PROFILES, cell_link_model, link_fingerprint

__all__ = [
    "IMPAIRMENT_CLASSES",
    "TASKS",
    "CampaignSpec",
    "CampaignSpecError",
    "Cell",
    "key_link_fingerprint",
    "load_spec",
    "parse_spec",
    "run_key",
]

#: The impairment classes of the link model (``v2vproto.traces.link``).
IMPAIRMENT_CLASSES = ("N0", "N1", "N2", "N3")
#: What a cell can run.
TASKS = ("replay", "conformance", "congestion", "context")
#: Link-model profiles a campaign may name (defined in ``calibration.py``).
LINK_PROFILES = PROFILES

_TOP_KEYS = {"campaign", "grid", "conformance"}
_CAMPAIGN_KEYS = {"name", "description", "task", "duration", "aircraft", "link"}
_GRID_KEYS = {"scenario", "density", "impairment", "fault", "auth", "seeds"}
_CONFORMANCE_KEYS = {"iut", "cases", "timeout"}


class CampaignSpecError(ValueError):
    """A campaign file is unreadable or invalid; the message names the key."""

    def __init__(self, key: str, problem: str, *, source: str | None = None) -> None:
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{key}: {problem}" if key else f"{where}{problem}")
        self.key = key
        self.problem = problem


@dataclass(frozen=True, order=True)
class Cell:
    """One run of a campaign: every parameter the task needs, nothing else.

    Cells are plain picklable values, so they travel to worker processes and
    Dask workers unchanged.
    """

    task: str
    scenario: str
    density: float
    impairment: str
    fault: str
    auth: bool
    seed: int
    duration: float
    aircraft: int = 40
    link: str = "calibrated"
    #: conformance only: the IUT command, case selection and per-case timeout
    iut: tuple[str, ...] = ()
    cases: tuple[str, ...] = ()
    timeout: float = 0.0
    #: replay only: the fingerprint of the link model the cell runs (the
    #: profile's values with the cell's impairment class) [CMP-006]; set when
    #: the cell is made, so it travels with the cell to the workers, which
    #: check that their own profile has the same values
    link_fp: str = field(default="", init=False)

    def __post_init__(self) -> None:
        if self.task in LINK_TASKS:
            fp = link_fingerprint(cell_link_model(self.link, self.impairment))
            object.__setattr__(self, "link_fp", fp)

    @property
    def key(self) -> str:
        """A stable, readable key naming every parameter of the run [CMP-002]:
        for a replay cell also the fingerprint of its link model's values
        (``link`` and 10 hex digits) [CMP-006].

        Two cells with the same key are the same run; a resumed campaign
        skips every cell whose key already has a row.
        """
        parts = [
            self.task,
            self.scenario,
            f"d{_num(self.density)}",
            self.impairment,
            self.fault,
            "auth" if self.auth else "noauth",
            f"s{self.seed}",
            f"t{_num(self.duration)}",
            f"a{self.aircraft}",
            self.link,
        ]
        if self.link_fp:
            parts.append(f"link{self.link_fp}")
        if self.task == "conformance":
            digest = hashlib.sha256(
                json.dumps([list(self.iut), list(self.cases), self.timeout]).encode()
            ).hexdigest()[:10]
            parts.append(f"iut{digest}")
        return "/".join(parts)

    @property
    def run_key(self) -> str:
        """The key without the link fingerprint: the run, whatever values of
        its link profile it ran with (:func:`run_key`)."""
        return run_key(self.key)

    def params(self) -> dict[str, Any]:
        """The cell's grid coordinates, as the results table records them."""
        return {
            "task": self.task,
            "scenario": self.scenario,
            "density": self.density,
            "impairment": self.impairment,
            "fault": self.fault,
            "auth": self.auth,
            "seed": self.seed,
            "duration": self.duration,
            "aircraft": self.aircraft,
            "link": self.link,
        }


#: The tasks that run the link model, so whose cell keys carry its
#: fingerprint [CMP-006].
LINK_TASKS = ("replay", "congestion", "context")

#: Where a key's link fingerprint is: right after the profile name.
_LINK_PART_INDEX = 10
_LINK_PART = re.compile(r"link([0-9a-f]{10})")


def _link_part(key: str) -> tuple[list[str], str | None]:
    parts = key.split("/")
    if len(parts) > _LINK_PART_INDEX:
        m = _LINK_PART.fullmatch(parts[_LINK_PART_INDEX])
        if m:
            del parts[_LINK_PART_INDEX]
            return parts, m.group(1)
    return parts, None


def run_key(key: str) -> str:
    """A cell key without its link fingerprint [CMP-006]: two rows with the
    same run key are the same run, made with the same or with other values of
    the link profile.  A key without a fingerprint (a conformance cell's, or a
    row of an older toolkit) is its own run key."""
    return "/".join(_link_part(key)[0])


def key_link_fingerprint(key: str) -> str | None:
    """The link fingerprint a cell key carries, or None."""
    return _link_part(key)[1]


def _num(x: float) -> str:
    """A number in its shortest stable form: 50.0 -> '50', 2.5 -> '2.5'."""
    return f"{x:g}" if float(x) != int(x) else str(int(x))


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign file."""

    name: str
    task: str
    duration: float
    scenario: tuple[str, ...]
    density: tuple[float, ...]
    impairment: tuple[str, ...]
    fault: tuple[str, ...]
    auth: tuple[bool, ...]
    seeds: tuple[int, ...]
    aircraft: int = 40
    link: str = "calibrated"
    description: str = ""
    iut: tuple[str, ...] = ()
    cases: tuple[str, ...] = ("*",)
    timeout: float = 10.0
    source: str | None = field(default=None, compare=False)

    def cells(self) -> list[Cell]:
        """The grid, expanded in file order (seed varies fastest)."""
        conf = self.task == "conformance"
        return [
            Cell(
                task=self.task,
                scenario=s,
                density=d,
                impairment=i,
                fault=f,
                auth=a,
                seed=seed,
                duration=self.duration,
                aircraft=self.aircraft,
                link=self.link,
                iut=self.iut if conf else (),
                cases=self.cases if conf else (),
                timeout=self.timeout if conf else 0.0,
            )
            for s, d, i, f, a, seed in itertools.product(
                self.scenario, self.density, self.impairment, self.fault, self.auth, self.seeds
            )
        ]

    def __len__(self) -> int:
        return (
            len(self.scenario) * len(self.density) * len(self.impairment)
            * len(self.fault) * len(self.auth) * len(self.seeds)
        )

    def fingerprint(self) -> str:
        """A short hash of everything that decides which runs the campaign
        makes and what they compute (not its name or description) [CMP-004]."""
        d = asdict(self)
        for k in ("name", "description", "source"):
            d.pop(k)
        if self.task != "conformance":
            for k in ("iut", "cases", "timeout"):
                d.pop(k)
        blob = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:12]


# -- parsing ---------------------------------------------------------------


def load_spec(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CampaignSpecError("", "no such file", source=str(p)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CampaignSpecError("", f"cannot read ({exc})", source=str(p)) from None
    return parse_spec(text, source=str(p))


def parse_spec(text: str, *, source: str | None = None) -> CampaignSpec:
    """Validate the TOML text of a campaign file."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CampaignSpecError("", f"not valid TOML ({exc})", source=source) from None
    try:
        return _build(doc, source)
    except CampaignSpecError as exc:
        if source and exc.args and not str(exc).startswith(f"{source}: "):
            raise CampaignSpecError(exc.key, exc.problem, source=source) from None
        raise


def _build(doc: Mapping[str, Any], source: str | None) -> CampaignSpec:
    _no_unknown(doc, _TOP_KEYS, "")
    camp = _table(doc, "campaign", required=True)
    grid = _table(doc, "grid", required=True)
    _no_unknown(camp, _CAMPAIGN_KEYS, "campaign")
    _no_unknown(grid, _GRID_KEYS, "grid")

    name = _string(camp, "campaign.name", "name", required=True)
    description = _string(camp, "campaign.description", "description") or ""
    task = _string(camp, "campaign.task", "task") or "replay"
    if task not in TASKS:
        raise CampaignSpecError("campaign.task", f"must be one of {', '.join(TASKS)}, got {task!r}")
    link = _string(camp, "campaign.link", "link") or "calibrated"
    if link not in LINK_PROFILES:
        raise CampaignSpecError("campaign.link", f"must be one of {', '.join(LINK_PROFILES)}, got {link!r}")
    duration = _positive(camp.get("duration", None), "campaign.duration", required=True)
    aircraft = camp.get("aircraft", 40)
    if isinstance(aircraft, bool) or not isinstance(aircraft, int) or not 2 <= aircraft <= 2000:
        raise CampaignSpecError("campaign.aircraft", f"must be an integer within 2..2000, got {aircraft!r}")

    scenario = _list(grid, "scenario", _string_item, required=True)
    _check_scenarios(scenario)
    density = _list(grid, "density", _positive_item, required=True)
    impairment = _list(grid, "impairment", _impairment_item, required=True)
    fault = _list(grid, "fault", _fault_item, default=("none",))
    auth = _list(grid, "auth", _bool_item, default=(True,))
    seeds = _seeds(grid)

    iut: tuple[str, ...] = ()
    cases: tuple[str, ...] = ("*",)
    timeout = 10.0
    conf = doc.get("conformance")
    if task == "conformance":
        if not isinstance(conf, Mapping):
            raise CampaignSpecError("conformance", "task 'conformance' needs a [conformance] table with iut = [...]")
        _no_unknown(conf, _CONFORMANCE_KEYS, "conformance")
        iut_value = conf.get("iut")
        if isinstance(iut_value, str):
            import shlex

            iut = tuple(shlex.split(iut_value))
        elif isinstance(iut_value, list) and iut_value and all(isinstance(x, str) for x in iut_value):
            iut = tuple(iut_value)
        else:
            raise CampaignSpecError("conformance.iut", "must be a command: a non-empty list of strings or a string")
        if not iut:
            raise CampaignSpecError("conformance.iut", "must not be empty")
        cases = _list(conf, "cases", _string_item, default=("*",), prefix="conformance")
        timeout = _positive(conf.get("timeout", 10.0), "conformance.timeout")
    elif conf is not None:
        raise CampaignSpecError("conformance", f"only allowed with task = 'conformance' (task is {task!r})")

    return CampaignSpec(
        name=name,
        description=description,
        task=task,
        duration=duration,
        aircraft=aircraft,
        link=link,
        scenario=scenario,
        density=density,
        impairment=impairment,
        fault=fault,
        auth=auth,
        seeds=seeds,
        iut=iut,
        cases=cases,
        timeout=timeout,
        source=source,
    )


def _no_unknown(table: Mapping[str, Any], allowed: set[str], prefix: str) -> None:
    for key in table:
        if key not in allowed:
            where = f"{prefix}.{key}" if prefix else key
            raise CampaignSpecError(where, f"unknown key (expected one of: {', '.join(sorted(allowed))})")


def _table(doc: Mapping[str, Any], key: str, *, required: bool) -> Mapping[str, Any]:
    value = doc.get(key)
    if value is None:
        if required:
            raise CampaignSpecError(key, f"missing table [{key}]")
        return {}
    if not isinstance(value, Mapping):
        raise CampaignSpecError(key, f"must be a table [{key}], got {type(value).__name__}")
    return value


def _string(table: Mapping[str, Any], where: str, key: str, *, required: bool = False) -> str | None:
    value = table.get(key)
    if value is None:
        if required:
            raise CampaignSpecError(where, "missing")
        return None
    if not isinstance(value, str) or not value.strip():
        raise CampaignSpecError(where, f"must be a non-empty string, got {value!r}")
    return value


def _positive(value: Any, where: str, *, required: bool = False) -> float:
    if value is None and required:
        raise CampaignSpecError(where, "missing (a positive number)")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0 or value != value:
        raise CampaignSpecError(where, f"must be a positive number, got {value!r}")
    return float(value)


def _string_item(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise CampaignSpecError(where, f"must be a non-empty string, got {value!r}")
    if "/" in value or "," in value or value != value.strip():
        raise CampaignSpecError(where, f"must not contain '/', ',' or surrounding spaces, got {value!r}")
    return value


def _fault_item(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise CampaignSpecError(where, f"must be a non-empty string, got {value!r}")
    if "/" in value or value != value.strip():
        raise CampaignSpecError(where, f"must not contain '/' or surrounding spaces, got {value!r}")
    from .tasks import check_fault_mix

    problem = check_fault_mix(value)
    if problem:
        raise CampaignSpecError(where, problem)
    return value


def _positive_item(value: Any, where: str) -> float:
    return _positive(value, where)


def _impairment_item(value: Any, where: str) -> str:
    if value not in IMPAIRMENT_CLASSES:
        raise CampaignSpecError(where, f"must be one of {', '.join(IMPAIRMENT_CLASSES)}, got {value!r}")
    return str(value)


def _bool_item(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise CampaignSpecError(where, f"must be true or false, got {value!r}")
    return value


def _list(
    table: Mapping[str, Any],
    key: str,
    item: Any,
    *,
    required: bool = False,
    default: Sequence[Any] | None = None,
    prefix: str = "grid",
) -> tuple[Any, ...]:
    where = f"{prefix}.{key}"
    value = table.get(key)
    if value is None:
        if required:
            raise CampaignSpecError(where, "missing (a non-empty list)")
        return tuple(default or ())
    if not isinstance(value, list):
        value = [value]
    if not value:
        raise CampaignSpecError(where, "must not be empty")
    items = tuple(item(v, f"{where}[{i}]") for i, v in enumerate(value))
    if len(set(items)) != len(items):
        dup = next(v for v in items if items.count(v) > 1)
        raise CampaignSpecError(where, f"lists {dup!r} twice")
    return items


def _seeds(grid: Mapping[str, Any]) -> tuple[int, ...]:
    value = grid.get("seeds")
    if value is None:
        raise CampaignSpecError("grid.seeds", "missing (a count, or a list of seeds)")
    if isinstance(value, bool):
        raise CampaignSpecError("grid.seeds", f"must be a count or a list of integers, got {value!r}")
    if isinstance(value, int):
        if value < 1:
            raise CampaignSpecError("grid.seeds", f"a count must be at least 1, got {value}")
        return tuple(range(value))
    if not isinstance(value, list) or not value:
        raise CampaignSpecError("grid.seeds", "must be a count or a non-empty list of integers")
    seeds = []
    for i, s in enumerate(value):
        if isinstance(s, bool) or not isinstance(s, int) or s < 0:
            raise CampaignSpecError(f"grid.seeds[{i}]", f"must be a non-negative integer, got {s!r}")
        seeds.append(s)
    if len(set(seeds)) != len(seeds):
        raise CampaignSpecError("grid.seeds", "lists a seed twice")
    return tuple(seeds)


def _check_scenarios(names: Sequence[str]) -> None:
    from .tasks import scenario_families

    known = scenario_families()
    for i, n in enumerate(names):
        if known and n not in known:
            raise CampaignSpecError(f"grid.scenario[{i}]", f"unknown scenario family {n!r} (known: {', '.join(known)})")

