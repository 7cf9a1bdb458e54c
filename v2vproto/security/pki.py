"""A deterministic test PKI on disk [PKI-030], [PKI-031].

``init_pki(dir)`` writes a root CA (self-signed), one authorization CA and N
aircraft authorization tickets, every private key derived from a seed (so the
same seed gives the same bytes), and a ``pki.json`` manifest::

    DIR/pki.json
    DIR/root.oer   DIR/root.key.pem
    DIR/aa.oer     DIR/aa.key.pem
    DIR/aircraft/<stationId>.oer   DIR/aircraft/<stationId>.key.pem

Certificates are COER, keys PKCS#8 PEM (unencrypted: test material only).
Operators' tickets carry every coordination function; the others lack
PRIORITY and CONTINGENCY [PKI-011].

By default the root and the authorization CA may issue the protocol's PSID
only, and the CA only with version-1 SSPs.  ``aa_psids`` makes a *broader*
CA (for conformance tests that need a ticket whose chain validates but which
does not grant the PSID [SEC-032], [TRU-004], or whose SSP is of another
version or length [PKI-012]); :func:`issue_ticket` issues such tickets.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from cryptography.hazmat.primitives import serialization

from ..reasons import Reason
from .certificates import Certificate, Credential, group_permissions, issue_certificate
from .crypto import private_key_from_seed
from .envelope import DEFAULT_PSID
from .errors import SecurityError
from .ssp import ALL_FUNCTIONS, BASIC_FUNCTIONS, FUNCTIONS, SSP_VERSION, make_ssp, ssp_functions
from .time import unix_to_time32

__all__ = [
    "DEFAULT_SEED",
    "BuiltPki",
    "PkiError",
    "PkiInfo",
    "build_pki",
    "init_pki",
    "issue_ticket",
    "load_ca_credential",
    "load_credential",
    "load_manifest",
]

DEFAULT_SEED = "v2vproto-test-pki"
MANIFEST = "pki.json"
#: Default aircraft station IDs are FIRST_STATION_ID, FIRST_STATION_ID + 1, ...
FIRST_STATION_ID = 1001


class PkiError(SecurityError):
    """A PKI directory cannot be created or read."""


@dataclass(frozen=True)
class PkiInfo:
    """What :func:`init_pki` made."""

    path: Path
    manifest: dict[str, Any]
    root: Credential
    aa: Credential
    aircraft: dict[int, Credential]


def _pem(cred: Credential) -> bytes:
    return cred.private_key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )


def _start_of_year() -> int:
    now = datetime.now(timezone.utc)
    return unix_to_time32(datetime(now.year, 1, 1, tzinfo=timezone.utc).timestamp())


def init_pki(
    directory: str | Path,
    *,
    n_aircraft: int = 4,
    operators: Iterable[int] | None = None,
    seed: str = DEFAULT_SEED,
    psid: int = DEFAULT_PSID,
    start: int | None = None,
    station_ids: Iterable[int] | None = None,
    aa_psids: Mapping[int, tuple[bytes, bytes] | None] | None = None,
    force: bool = False,
) -> PkiInfo:
    """Create a test PKI in ``directory`` (see the module docstring).

    ``operators`` are the station IDs whose tickets grant PRIORITY and
    CONTINGENCY (default: the first aircraft).  ``start`` is the Time32 at which
    every certificate becomes valid (default: 1 January of the current year,
    UTC); the root is valid 10 years, the authorization CA 5, tickets 2.
    ``aa_psids`` widens the authorization CA (see :func:`build_pki`).
    Refuses a non-empty directory unless ``force``.
    """
    base = Path(directory)
    if base.exists() and not base.is_dir():
        raise PkiError(Reason.INVALID_INPUT, "PKI-031", f"{base}: not a directory")
    if base.exists() and any(base.iterdir()) and not force:
        raise PkiError(Reason.INVALID_INPUT, "PKI-031", f"{base}: exists and is not empty (use --force to overwrite)")
    built = build_pki(n_aircraft=n_aircraft, operators=operators, seed=seed, psid=psid, start=start, station_ids=station_ids, aa_psids=aa_psids)
    return _write(base, built)


@dataclass(frozen=True)
class BuiltPki:
    """A test PKI in memory (what :func:`build_pki` returns)."""

    seed: str
    psid: int
    start: int
    operators: frozenset[int]
    root: Credential
    aa: Credential
    aircraft: dict[int, Credential]
    #: the ``aa_psids`` the PKI was built with (empty: the default CA)
    aa_psids: dict[int, tuple[bytes, bytes] | None] = field(default_factory=dict)

    def aa_permissions(self) -> dict[int, tuple[bytes, bytes] | None]:
        """PSID -> SSP range the authorization CA may issue."""
        return {self.psid: _DEFAULT_AA_RANGE, **self.aa_psids}


#: The default authorization CA's range for the protocol's PSID: the SSP
#: format version fixed, any function.
_DEFAULT_AA_RANGE = (bytes((SSP_VERSION, 0)), b"\xff\x00")


def build_pki(
    *,
    n_aircraft: int = 4,
    operators: Iterable[int] | None = None,
    seed: str = DEFAULT_SEED,
    psid: int = DEFAULT_PSID,
    start: int | None = None,
    station_ids: Iterable[int] | None = None,
    aa_psids: Mapping[int, tuple[bytes, bytes] | None] | None = None,
) -> BuiltPki:
    """The credentials of a test PKI, in memory (see :func:`init_pki`).

    ``aa_psids`` maps further PSIDs the authorization CA may issue to their
    SSP range (a BitmapSspRange ``(sspValue, sspBitmask)``, or None for any
    SSP); an entry for ``psid`` itself replaces its default range (version 1,
    any function), so None there lets the CA issue SSPs of any version and
    length.  The root then may issue every PSID of the CA (any SSP).  Without
    it (the default) the PKI is byte for byte the one of earlier versions.
    The aircraft tickets still grant ``psid`` only; :func:`issue_ticket`
    issues tickets with other permissions.
    """
    ids = list(station_ids) if station_ids is not None else [FIRST_STATION_ID + i for i in range(n_aircraft)]
    if len(set(ids)) != len(ids) or any(not 0 <= i <= 0xFFFFFFFF for i in ids):
        raise PkiError(Reason.INVALID_INPUT, "PKI-003", "station IDs must be distinct 32-bit values")
    ops = set(ids[:1] if operators is None else operators)
    unknown = ops - set(ids)
    if unknown:
        raise PkiError(Reason.INVALID_INPUT, "PKI-011", f"operators {sorted(unknown)} are not aircraft of this PKI")
    t0 = _start_of_year() if start is None else int(start)
    extra = {int(p): (None if r is None else (bytes(r[0]), bytes(r[1]))) for p, r in (aa_psids or {}).items()}
    for p, r in extra.items():
        if not 0 <= p < 1 << 32 or (r is not None and len(r[0]) != len(r[1])):
            raise PkiError(Reason.INVALID_INPUT, "PKI-022", f"aa_psids: bad PSID {p} or SSP range {r}")
    root_psids: dict[int, None] = {psid: None, **{p: None for p in extra}}
    aa_psids_all = {psid: _DEFAULT_AA_RANGE, **extra}

    root_key = private_key_from_seed(seed, "root")
    root_cert = issue_certificate(
        subject_key=root_key.public_key(),
        issuer=None,
        self_key=root_key,
        start=t0,
        duration=("years", 10),
        name="v2vproto test root CA",
        cert_issue_permissions=[group_permissions(root_psids, min_chain_length=2)],
    )
    root = Credential(root_cert, root_key)
    aa_key = private_key_from_seed(seed, "aa")
    aa_cert = issue_certificate(
        subject_key=aa_key.public_key(),
        issuer=root,
        start=t0,
        duration=("years", 5),
        name="v2vproto test authorization CA",
        cert_issue_permissions=[group_permissions(aa_psids_all)],
    )
    aa = Credential(aa_cert, aa_key)
    aircraft: dict[int, Credential] = {}
    for sid in ids:
        functions = ALL_FUNCTIONS if sid in ops else BASIC_FUNCTIONS
        aircraft[sid] = _ticket(seed, aa, t0, sid, {psid: make_ssp(functions)})
    return BuiltPki(seed, psid, t0, frozenset(ops), root, aa, aircraft, extra)


def _ticket(seed: str, aa: Credential, start: int, station_id: int, app_permissions: Mapping[int, bytes | None]) -> Credential:
    key = private_key_from_seed(seed, f"aircraft-{station_id}")
    cert = issue_certificate(
        subject_key=key.public_key(),
        issuer=aa,
        start=start,
        duration=("years", 2),
        station_id=station_id,
        app_permissions=app_permissions,
    )
    return Credential(cert, key)


def issue_ticket(pki: BuiltPki, station_id: int, app_permissions: Mapping[int, bytes | None] | None = None) -> Credential:
    """An aircraft ticket of ``pki``'s authorization CA with chosen
    permissions: PSID -> SSP octets (None: no SSP).  The default is the
    PKI's PSID with the basic functions.  The key is derived as for the
    PKI's own tickets (label ``aircraft-<stationId>`` [PKI-030]) and the
    validity is theirs (2 years from the PKI's start).

    Nothing is checked against the CA's range: a ticket the CA may not issue
    is made all the same, and a receiver refuses its chain
    (INCONSISTENT_CHAIN_PERMISSIONS [PKI-022]).
    """
    if not 0 <= station_id <= 0xFFFFFFFF:
        raise PkiError(Reason.INVALID_INPUT, "PKI-003", "a station ID is a 32-bit value")
    perms = {pki.psid: make_ssp(BASIC_FUNCTIONS)} if app_permissions is None else dict(app_permissions)
    if not perms:
        raise PkiError(Reason.INVALID_INPUT, "PKI-001", "a ticket must grant at least one PSID")
    return _ticket(pki.seed, pki.aa, pki.start, station_id, perms)


def _write(base: Path, built: BuiltPki) -> PkiInfo:
    seed, psid, t0, ops = built.seed, built.psid, built.start, built.operators
    root, aa, aircraft = built.root, built.aa, built.aircraft
    root_cert = root.certificate
    (base / "aircraft").mkdir(parents=True, exist_ok=True)

    def write(name: str, cred: Credential) -> dict[str, str]:
        (base / f"{name}.oer").write_bytes(cred.certificate.coer)
        (base / f"{name}.key.pem").write_bytes(_pem(cred))
        return {"certificate": f"{name}.oer", "key": f"{name}.key.pem", "hashedId8": cred.hashed_id8.hex()}

    manifest: dict[str, Any] = {
        "format": "v2vproto-pki/1",
        "seed": seed,
        "psid": psid,
        "start": t0,
        "sspFormat": {"version": SSP_VERSION, "bits": list(FUNCTIONS)},
        "root": {"name": root_cert.name, **write("root", root)},
        "cas": [{"name": "aa", "role": "authorization CA", "issuer": root.hashed_id8.hex(), **write("aa", aa)}],
        "aircraft": [],
    }
    if built.aa_psids:  # a broader authorization CA (absent by default, so the default manifest is unchanged)
        manifest["cas"][0]["psids"] = {
            str(p): None if r is None else {"sspValue": r[0].hex(), "sspBitmask": r[1].hex()}
            for p, r in sorted(built.aa_permissions().items())
        }
    for sid, cred in aircraft.items():
        entry = write(f"aircraft/{sid}", cred)
        ssp = cred.certificate.psid_ssps[psid]  # what the ticket grants, read back from it
        granted = ssp_functions(ssp)
        manifest["aircraft"].append(
            {
                "stationId": sid,
                "operator": sid in ops,
                "functions": [f for f in FUNCTIONS if f in granted],
                "ssp": ssp.hex(),
                "issuer": aa.hashed_id8.hex(),
                "validity": list(cred.certificate.validity),
                **entry,
            }
        )
    (base / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return PkiInfo(base, manifest, root, aa, aircraft)


def load_manifest(directory: str | Path) -> dict[str, Any]:
    """The ``pki.json`` of a PKI directory."""
    path = Path(directory) / MANIFEST
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise PkiError(Reason.INVALID_INPUT, "PKI-031", f"{path}: no such file (not a PKI directory?)") from None
    except ValueError as exc:
        raise PkiError(Reason.INVALID_INPUT, "PKI-031", f"{path}: not JSON ({exc})") from None


def _load(base: Path, entry: dict[str, Any]) -> Credential:
    try:
        cert = Certificate.from_bytes((base / entry["certificate"]).read_bytes())
        key = serialization.load_pem_private_key((base / entry["key"]).read_bytes(), password=None)
    except (OSError, KeyError, ValueError) as exc:
        raise PkiError(Reason.INVALID_INPUT, "PKI-031", f"cannot load credential: {exc}") from None
    from cryptography.hazmat.primitives.asymmetric import ec

    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise PkiError(Reason.INVALID_INPUT, "PKI-031", "key is not an EC private key")
    return Credential(cert, key)


def load_credential(directory: str | Path, station_id: int) -> Credential:
    """The certificate and private key of aircraft ``station_id``."""
    base = Path(directory)
    for entry in load_manifest(base)["aircraft"]:
        if entry["stationId"] == station_id:
            return _load(base, entry)
    raise PkiError(Reason.CERTIFICATE_NOT_FOUND, "PKI-031", f"station {station_id} is not in {base / MANIFEST}")


def load_ca_credential(directory: str | Path, name: str = "aa") -> Credential:
    """A CA credential of the PKI: ``root`` or ``aa``."""
    base = Path(directory)
    manifest = load_manifest(base)
    if name == "root":
        return _load(base, manifest["root"])
    for entry in manifest.get("cas", []):
        if entry["name"] == name:
            return _load(base, entry)
    raise PkiError(Reason.CERTIFICATE_NOT_FOUND, "PKI-031", f"no CA named {name!r}")
