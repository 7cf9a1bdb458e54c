"""A strict reader of canonical OER (X.696 CANONICAL-OER) for the 1609.2
profile: certificates [PKI-001], [PKI-004], [PKI-005] and the envelope's
building blocks [SEC-001].

asn1tools' OER decoder is tolerant (set padding bits, non-minimal lengths,
quantities and integers, DEFAULT values encoded all decode) and quadratic in
its input, so it is not the judge of canonical form.  This reader is: one
pass, each octet looked at once, and every encoding other than the one
canonical OER allows is a :class:`Fault` naming the rule.  It reads exactly
the value space of the profile (what spec/security.md allows), and returns
values in asn1tools' representation (SEQUENCE -> dict with DEFAULTs filled
in, CHOICE -> (name, value), NULL -> None), so a test can compare it with
asn1tools' decode of the same octets.

The rules it enforces, with X.696's clauses:

* preamble: one bit per OPTIONAL/DEFAULT root component (after the extension
  bit when the type is extensible), padded to a whole octet with zero bits
  (X.696 16.2.2);
* length determinant: short form below 128, else the long form in the fewest
  octets (X.696 8.6);
* quantity of a SEQUENCE OF: a length octet and the fewest octets (X.696
  20.6);
* unconstrained or semi-constrained INTEGER: length and the fewest octets
  (X.696 10.3, 10.4);
* a DEFAULT component holding its default is absent (X.696 16.2.3 / X.680);
* a CHOICE tag is one octet for the tags used here (X.696 20.1).

Counts are bounded before elements are read [PKI-005], so the cost of a read
is linear in its input and bounded by a constant for a certificate.
"""

from __future__ import annotations

import struct
from typing import Any

__all__ = [
    "ELEMENT_BUDGET",
    "FRAME_ELEMENT_BUDGET",
    "MAX_INTEGER_OCTETS",
    "Fault",
    "read_certificate",
    "read_length",
    "read_point",
    "read_quantity",
]

#: SEQUENCE OF elements one certificate may hold, all lists together [PKI-005].
ELEMENT_BUDGET = 32
#: ... and all the certificates one frame carries, together [SEC-021], [PKI-005].
FRAME_ELEMENT_BUDGET = 16
#: Octets of an unconstrained integer (minChainLength, chainLengthRange) and
#: of a PSID [PKI-005], [SEC-002].
MAX_INTEGER_OCTETS = 4

_NONCANONICAL = "PKI-004"
_PROFILE = "PKI-001"
_BUDGET = "PKI-005"
_OVER_BUDGET = f"more SEQUENCE OF elements than the profile allows ({ELEMENT_BUDGET} in a certificate, {FRAME_ELEMENT_BUDGET} in a frame's)"


class Fault(Exception):
    """Octets that are not the canonical encoding of a value of the profile:
    ``rule`` forbids what ``detail`` describes."""

    def __init__(self, rule: str, detail: str) -> None:
        self.rule = rule
        self.detail = detail
        super().__init__(f"{detail} [{rule}]")


def read_length(b: bytes, p: int, end: int, rule: str) -> tuple[int, int]:
    """A canonical length determinant at ``p``: (length, next position).
    ``rule`` is the rule a non-canonical form breaks."""
    if p >= end:
        raise Fault(rule, "ends inside a length determinant")
    first = b[p]
    if first < 0x80:
        return first, p + 1
    n = first & 0x7F
    if n == 0 or n > 3 or p + 1 + n > end:
        raise Fault(rule, "bad length determinant")
    if n == 1:
        value = b[p + 1]
    elif n == 2:
        value = (b[p + 1] << 8) | b[p + 2]
    else:
        value = (b[p + 1] << 16) | (b[p + 2] << 8) | b[p + 3]
    if value < 0x80 or b[p + 1] == 0:
        raise Fault(rule, f"non-canonical length determinant {b[p : p + 1 + n].hex()} (not the fewest octets)")
    return value, p + 1 + n


def read_quantity(b: bytes, p: int, end: int, rule: str) -> tuple[int, int]:
    """The canonical quantity of a SEQUENCE OF: a length octet and the fewest
    octets of the count (``01 01`` for one, never ``02 00 01``)."""
    if p >= end:
        raise Fault(rule, "ends inside a SEQUENCE OF quantity")
    n = b[p]
    if n == 0 or n > 3 or p + 1 + n > end:
        raise Fault(rule, f"bad SEQUENCE OF quantity length {n}")
    if n > 1 and b[p + 1] == 0:
        raise Fault(rule, f"non-canonical SEQUENCE OF quantity {b[p : p + 1 + n].hex()} (not the fewest octets)")
    return int.from_bytes(b[p + 1 : p + 1 + n], "big"), p + 1 + n


def read_point(b: bytes, p: int, end: int, rule: str) -> tuple[tuple[str, Any], int]:
    """An EccP256CurvePoint (any root alternative)."""
    if p >= end:
        raise Fault(rule, "ends inside an EccP256CurvePoint")
    tag = b[p]
    p += 1
    if tag == 0x81:
        return ("fill", None), p
    if tag in (0x80, 0x82, 0x83):
        if p + 32 > end:
            raise Fault(rule, "ends inside an EccP256CurvePoint")
        name = "x-only" if tag == 0x80 else ("compressed-y-0" if tag == 0x82 else "compressed-y-1")
        return (name, b[p : p + 32]), p + 32
    if tag == 0x84:
        if p + 64 > end:
            raise Fault(rule, "ends inside an EccP256CurvePoint")
        return ("uncompressedP256", {"x": b[p : p + 32], "y": b[p + 32 : p + 64]}), p + 64
    raise Fault(rule, f"EccP256CurvePoint tag {tag:02x} is not an alternative")


def _uint(b: bytes, p: int, end: int, what: str) -> tuple[int, int]:
    """A semi-constrained INTEGER (0..MAX) at ``p``: length and the fewest
    octets (at most :data:`MAX_INTEGER_OCTETS`)."""
    n = b[p] if p < end else 0
    if n == 0 or n > MAX_INTEGER_OCTETS or p + 1 + n > end:
        raise Fault(_PROFILE if n else _NONCANONICAL, f"{what}: integer of {n} octets")
    if n > 1 and b[p + 1] == 0:
        raise Fault(_NONCANONICAL, f"{what}: non-minimal integer {b[p + 1 : p + 1 + n].hex()}")
    return int.from_bytes(b[p + 1 : p + 1 + n], "big"), p + 1 + n


class _Cursor:
    """One certificate being read: position, end, and the element budget."""

    __slots__ = ("b", "end", "p", "budget")

    def __init__(self, b: bytes, p: int, end: int, budget: int) -> None:
        self.b = b
        self.p = p
        self.end = end
        self.budget = budget

    def take(self, n: int, what: str) -> bytes:
        p = self.p
        if p + n > self.end:
            raise Fault(_PROFILE, f"the certificate ends inside {what}")
        self.p = p + n
        return self.b[p : p + n]

    def octet(self, what: str) -> int:
        p = self.p
        if p >= self.end:
            raise Fault(_PROFILE, f"the certificate ends inside {what}")
        self.p = p + 1
        return self.b[p]

    def preamble(self, allowed: int, what: str) -> int:
        """A one-octet preamble; bits outside ``allowed`` are padding (or an
        extension bit the caller handles through ``allowed``)."""
        p = self.p
        if p >= self.end:
            raise Fault(_PROFILE, f"the certificate ends inside the {what} preamble")
        pre = self.b[p]
        self.p = p + 1
        if pre & ~allowed & 0xFF:
            raise Fault(_NONCANONICAL, f"{what}: padding bits {pre & ~allowed & 0xFF:02x} set in the preamble")
        return pre

    def length(self) -> int:
        n, self.p = read_length(self.b, self.p, self.end, _NONCANONICAL)
        return n

    def octets(self, what: str, lo: int = 0, hi: int | None = None) -> bytes:
        n = self.length()
        if n < lo or (hi is not None and n > hi):
            raise Fault(_PROFILE, f"{what}: size {n} outside {lo}..{hi if hi is not None else 'MAX'}")
        return self.take(n, what)

    def count(self, what: str) -> int:
        n, self.p = read_quantity(self.b, self.p, self.end, _NONCANONICAL)
        self.budget -= n
        if self.budget < 0:
            raise Fault(_BUDGET, f"{what}: {_OVER_BUDGET}")
        return n

    def unsigned(self, what: str) -> int:
        """A semi-constrained INTEGER (0..MAX): length and the fewest octets."""
        value, self.p = _uint(self.b, self.p, self.end, what)
        return value

    def signed(self, what: str) -> int:
        """An unconstrained INTEGER: length and the fewest two's complement octets."""
        p, b = self.p, self.b
        n = b[p] if p < self.end else 0
        if n == 0 or n > MAX_INTEGER_OCTETS or p + 1 + n > self.end:
            raise Fault(_PROFILE if n else _NONCANONICAL, f"{what}: integer of {n} octets")
        raw = b[p + 1 : p + 1 + n]
        if n > 1 and ((raw[0] == 0 and raw[1] < 0x80) or (raw[0] == 0xFF and raw[1] >= 0x80)):
            raise Fault(_NONCANONICAL, f"{what}: non-minimal integer {raw.hex()}")
        self.p = p + 1 + n
        return int.from_bytes(raw, "big", signed=True)

    def open_type_end(self, what: str) -> int:
        """The end of an open type (an extension alternative's value)."""
        n = self.length()
        if self.p + n > self.end:
            raise Fault(_PROFILE, f"the certificate ends inside {what}")
        return self.p + n

    def close(self, stop: int, what: str) -> None:
        if self.p != stop:
            raise Fault(_NONCANONICAL, f"{what}: the open type's length is not the length of its value")


def read_certificate(b: bytes, p: int, end: int, budget: int = ELEMENT_BUDGET) -> tuple[dict[str, Any], int, int, int, int]:
    """Read one explicit certificate of the profile starting at ``p`` (not
    past ``end``): (value, toBeSigned start, toBeSigned end, certificate end,
    the element budget left).  ``budget`` is the SEQUENCE OF elements it may
    hold (a frame's certificates share one budget) [PKI-005].  Raises
    :class:`Fault`."""
    # the fixed head: preamble (signature present, 7 padding bits), version 3,
    # type explicit, issuer sha256AndDigest <8> | self sha256
    if p + 5 > end:
        raise Fault(_PROFILE, "the certificate ends inside its head")
    pre = b[p]
    if pre != 0x80:
        if pre & 0x7F:
            raise Fault(_NONCANONICAL, f"Certificate: padding bits {pre & 0x7F:02x} set in the preamble")
        raise Fault(_PROFILE, "an explicit certificate carries a signature")
    if b[p + 1] != 3:
        raise Fault(_PROFILE, "certificate version is not 3")
    ctype = b[p + 2]
    if ctype != 0:
        raise Fault(_PROFILE, "only explicit certificates are supported" if ctype == 1 else f"certificate type {ctype}")
    tag = b[p + 3]
    issuer: tuple[str, Any]
    if tag == 0x80:
        if p + 12 > end:
            raise Fault(_PROFILE, "the certificate ends inside the issuer digest")
        issuer = ("sha256AndDigest", b[p + 4 : p + 12])
        tbs_start = p + 12
    elif tag == 0x81:
        if b[p + 4] != 0:
            raise Fault(_PROFILE, "self-signed certificates must use sha256")
        issuer = ("self", "sha256")
        tbs_start = p + 5
    else:
        raise Fault(_PROFILE, f"issuer alternative {tag:02x} is not supported")
    tbs, q, budget = _read_tbs_certificate(b, tbs_start, end, budget)
    tbs_end = q
    # signature: ecdsaNistP256Signature with an x-only rSig [PKI-004]
    if q + 66 > end:
        raise Fault(_PROFILE, "the certificate ends inside its signature")
    if b[q] != 0x80:
        raise Fault(_PROFILE, "an explicit certificate needs an ecdsaNistP256Signature")
    if b[q + 1] != 0x80:
        raise Fault(_NONCANONICAL, f"the certificate's rSig must be x-only (tag 80), not {b[q + 1]:02x}")
    value = {
        "version": 3,
        "type": "explicit",
        "issuer": issuer,
        "toBeSigned": tbs,
        "signature": ("ecdsaNistP256Signature", {"rSig": ("x-only", b[q + 2 : q + 34]), "sSig": b[q + 34 : q + 66]}),
    }
    return value, tbs_start, tbs_end, q + 66, budget


def _read_tbs_certificate(b: bytes, p: int, end: int, budget: int) -> tuple[dict[str, Any], int, int]:
    """toBeSigned at ``p``: (value, the position after it, the element budget
    left).  A ticket's components (binaryId, validity, appPermissions, key)
    are read here with locals, the rarer ones through a :class:`_Cursor`: a
    frame may carry four tickets, and each call is a cost [SEC-008]."""
    # preamble: extension, region, assuranceLevel, appPermissions,
    # certIssuePermissions, certRequestPermissions, canRequestRollover,
    # encryptionKey (eight bits: no padding)
    if p >= end:
        raise Fault(_PROFILE, "the certificate ends inside the toBeSigned preamble")
    pre = b[p]
    if pre & 0x80:
        raise Fault(_PROFILE, "certificates of this profile carry no toBeSigned extension component")
    if pre & 0x40:
        raise Fault(_PROFILE, "certificates of this profile carry no region")
    if not pre & 0x18:
        raise Fault(_PROFILE, "neither appPermissions nor certIssuePermissions present")
    # id: CertificateId, a CHOICE
    if p + 1 >= end:
        raise Fault(_PROFILE, "the certificate ends inside id")
    tag = b[p + 1]
    p += 2
    ident: tuple[str, Any]
    if tag == 0x82:  # binaryId, a ticket's station ID [PKI-003]
        n, p = read_length(b, p, end, _NONCANONICAL)
        if n < 1 or n > 64:
            raise Fault(_PROFILE, f"binaryId: size {n} outside 1..64")
        if p + n > end:
            raise Fault(_PROFILE, "the certificate ends inside binaryId")
        if n != 4:
            raise Fault("PKI-003", "binaryId must be the 4-octet station ID")
        ident = ("binaryId", b[p : p + 4])
        p += 4
    elif tag == 0x81:  # name, a CA's
        n, p = read_length(b, p, end, _NONCANONICAL)
        if n > 255:
            raise Fault(_PROFILE, f"name: size {n} outside 0..255")
        if p + n > end:
            raise Fault(_PROFILE, "the certificate ends inside name")
        try:
            ident = ("name", b[p : p + n].decode("utf-8"))
        except UnicodeDecodeError:
            raise Fault(_PROFILE, "name is not UTF-8") from None
        p += n
    elif tag == 0x80:
        c = _Cursor(b, p, end, budget)
        ident = ("linkageData", _read_linkage_data(c))
        p = c.p
    elif tag == 0x83:
        ident = ("none", None)
    else:
        raise Fault(_PROFILE, f"CertificateId alternative {tag:02x} is not supported")
    # cracaId <3>, crlSeries <2>, validityPeriod: start <4>, duration <tag> <2>
    if p + 12 > end:
        raise Fault(_PROFILE, "the certificate ends inside its validityPeriod")
    craca, crl_series, start, unit, count = _VALIDITY.unpack_from(b, p)
    if not 0x80 <= unit <= 0x86:
        raise Fault(_PROFILE, f"Duration alternative {unit:02x}")
    tbs: dict[str, Any] = {
        "id": ident,
        "cracaId": craca,
        "crlSeries": crl_series,
        "validityPeriod": {"start": start, "duration": (_DURATIONS[unit - 0x80], count)},
    }
    p += 12
    if pre & 0x20:
        if p + 1 > end:
            raise Fault(_PROFILE, "the certificate ends inside assuranceLevel")
        tbs["assuranceLevel"] = b[p : p + 1]
        p += 1
    if pre & 0x10:
        tbs["appPermissions"], p, budget = _read_psid_ssps(b, p, end, budget)
    if pre & 0x0F:  # a CA's permissions, and what tickets of the profile do not carry
        c = _Cursor(b, p, end, budget)
        if pre & 0x08:
            tbs["certIssuePermissions"] = _read_group_permissions(c, "certIssuePermissions")
        if pre & 0x04:
            tbs["certRequestPermissions"] = _read_group_permissions(c, "certRequestPermissions")
        if pre & 0x02:
            tbs["canRequestRollover"] = None
        if pre & 0x01:
            tbs["encryptionKey"] = _read_public_encryption_key(c)
        p, budget = c.p, c.budget
    # verifyKeyIndicator: verificationKey ecdsaNistP256, a compressed point
    if p + 35 > end:
        raise Fault(_PROFILE, "the certificate ends inside verifyKeyIndicator")
    if b[p] != 0x80 or b[p + 1] != 0x80:
        raise Fault(_PROFILE, "verifyKeyIndicator must be an ecdsaNistP256 verificationKey")
    form = b[p + 2]
    if form != 0x82 and form != 0x83:
        raise Fault(_PROFILE, "the verification key must be a compressed point (canonical form)")
    tbs["verifyKeyIndicator"] = ("verificationKey", ("ecdsaNistP256", ("compressed-y-0" if form == 0x82 else "compressed-y-1", b[p + 3 : p + 35])))
    return tbs, p + 35, budget


_DURATIONS = ("microseconds", "milliseconds", "seconds", "minutes", "hours", "sixtyHours", "years")
#: cracaId, crlSeries, validityPeriod start, the Duration's tag and its Uint16
_VALIDITY = struct.Struct(">3sHIBH")


def _read_linkage_data(c: _Cursor) -> dict[str, Any]:
    pre = c.preamble(0x80, "LinkageData")
    value: dict[str, Any] = {
        "iCert": int.from_bytes(c.take(2, "iCert"), "big"),
        "linkage-value": c.take(9, "linkage-value"),
    }
    if pre & 0x80:
        value["group-linkage-value"] = {"jValue": c.take(4, "jValue"), "value": c.take(9, "value")}
    return value


def _read_psid_ssps(b: bytes, p: int, end: int, budget: int) -> tuple[list[dict[str, Any]], int, int]:
    # the longest list of a ticket (a frame's four tickets may hold 16
    # elements): read with locals, not cursor calls [SEC-008]
    count, p = read_quantity(b, p, end, _NONCANONICAL)
    budget -= count
    if budget < 0:
        raise Fault(_BUDGET, f"appPermissions: {_OVER_BUDGET}")
    out = []
    for _ in range(count):
        if p >= end:
            raise Fault(_PROFILE, "the certificate ends inside appPermissions")
        pre = b[p]
        if pre & 0x7F:
            raise Fault(_NONCANONICAL, f"PsidSsp: padding bits {pre & 0x7F:02x} set in the preamble")
        # psid: a semi-constrained INTEGER, as _uint reads it (inlined: the
        # one value every element has; 2 octets for the profile's PSID)
        n = b[p + 1] if p + 1 < end else 0
        q = p + 2 + n
        if n == 0 or n > MAX_INTEGER_OCTETS or q > end:
            raise Fault(_PROFILE if n else _NONCANONICAL, f"psid: integer of {n} octets")
        if n == 1:
            psid = b[p + 2]
        elif b[p + 2] == 0:
            raise Fault(_NONCANONICAL, f"psid: non-minimal integer {b[p + 2 : q].hex()}")
        elif n == 2:
            psid = (b[p + 2] << 8) | b[p + 3]
        else:
            psid = int.from_bytes(b[p + 2 : q], "big")
        p = q
        if not pre:
            out.append({"psid": psid})
            continue
        if p >= end:
            raise Fault(_PROFILE, "the certificate ends inside an ssp")
        tag = b[p]
        if tag == 0x80:
            # the opaque SSP's length: a short form, or the canonical two-octet
            # long form of 256 and more, read here; any other octets, by read_length
            q = p + 1
            n = b[q] if q < end else 0x100
            if n < 0x80:
                p = q + 1
            elif n == 0x82 and q + 3 <= end and b[q + 1]:
                n = (b[q + 1] << 8) | b[q + 2]
                p = q + 3
            else:
                n, p = read_length(b, q, end, _NONCANONICAL)
            if p + n > end:
                raise Fault(_PROFILE, "the certificate ends inside an opaque SSP")
            out.append({"psid": psid, "ssp": ("opaque", b[p : p + n])})
            p += n
        elif tag == 0x81:  # bitmapSsp, an extension alternative: an open type
            outer, p = read_length(b, p + 1, end, _NONCANONICAL)
            stop = p + outer
            n, p = read_length(b, p, end, _NONCANONICAL)
            if n > 31:
                raise Fault(_PROFILE, f"bitmapSsp: size {n} outside 0..31")
            if p + n != stop:
                raise Fault(_NONCANONICAL, "bitmapSsp: the open type's length is not the length of its value")
            if stop > end:
                raise Fault(_PROFILE, "the certificate ends inside a bitmapSsp")
            out.append({"psid": psid, "ssp": ("bitmapSsp", b[p:stop])})
            p = stop
        else:
            raise Fault(_PROFILE, f"ServiceSpecificPermissions alternative {tag:02x} is not supported")
    return out, p, budget


def _read_group_permissions(c: _Cursor, what: str) -> list[dict[str, Any]]:
    out = []
    for _ in range(c.count(what)):
        pre = c.preamble(0xE0, "PsidGroupPermissions")
        tag = c.octet("subjectPermissions")
        subject: tuple[str, Any]
        if tag == 0x80:
            subject = ("explicit", _read_psid_ssp_ranges(c))
        elif tag == 0x81:
            subject = ("all", None)
        else:
            raise Fault(_PROFILE, f"SubjectPermissions alternative {tag:02x} is not supported")
        group: dict[str, Any] = {"subjectPermissions": subject, "minChainLength": 1, "chainLengthRange": 0, "eeType": (b"\x80", 8)}
        # DEFAULT components holding their default are absent in canonical OER
        if pre & 0x80:
            group["minChainLength"] = c.signed("minChainLength")
            if group["minChainLength"] == 1:
                raise Fault(_NONCANONICAL, "minChainLength present with its DEFAULT value 1")
        if pre & 0x40:
            group["chainLengthRange"] = c.signed("chainLengthRange")
            if group["chainLengthRange"] == 0:
                raise Fault(_NONCANONICAL, "chainLengthRange present with its DEFAULT value 0")
        if pre & 0x20:
            ee = c.take(1, "eeType")
            if ee == b"\x80":
                raise Fault(_NONCANONICAL, "eeType present with its DEFAULT value {app}")
            if ee[0] & 0x3F:
                raise Fault(_PROFILE, "eeType bits beyond app and enrol are set")
            group["eeType"] = (ee, 8)
        out.append(group)
    return out


def _read_psid_ssp_ranges(c: _Cursor) -> list[dict[str, Any]]:
    out = []
    for _ in range(c.count("SequenceOfPsidSspRange")):
        pre = c.preamble(0x80, "PsidSspRange")
        entry: dict[str, Any] = {"psid": c.unsigned("psid")}
        if pre & 0x80:
            tag = c.octet("sspRange")
            if tag == 0x80:
                entry["sspRange"] = ("opaque", [c.octets("opaque SspRange") for _ in range(c.count("opaque SspRange"))])
            elif tag == 0x81:
                entry["sspRange"] = ("all", None)
            elif tag == 0x82:  # bitmapSspRange, an extension alternative
                stop = c.open_type_end("bitmapSspRange")
                value = c.octets("sspValue", 1, 32)
                mask = c.octets("sspBitmask", 1, 32)
                c.close(stop, "bitmapSspRange")
                entry["sspRange"] = ("bitmapSspRange", {"sspValue": value, "sspBitmask": mask})
            else:
                raise Fault(_PROFILE, f"SspRange alternative {tag:02x} is not supported")
        out.append(entry)
    return out


def _read_public_encryption_key(c: _Cursor) -> dict[str, Any]:
    alg = c.octet("supportedSymmAlg")
    if alg != 0:
        raise Fault(_PROFILE, f"SymmAlgorithm {alg} is not supported")
    tag = c.octet("publicKey")
    if tag not in (0x80, 0x81):
        raise Fault(_PROFILE, f"BasePublicEncryptionKey alternative {tag:02x} is not supported")
    point, c.p = read_point(c.b, c.p, c.end, _PROFILE)
    name = "eciesNistP256" if tag == 0x80 else "eciesBrainpoolP256r1"
    return {"supportedSymmAlg": "aes128Ccm", "publicKey": (name, point)}
