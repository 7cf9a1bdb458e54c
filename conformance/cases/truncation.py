"""Frames cut short at every octet (spec/security.md SEC-002, PKI-001): a
digest-signed and a certificate-signed beacon, each cut after every one of
its octets but the last.  The expectation of each cut is written from the
structure of the frame, not from the oracle: a frame that ends inside the
certificate list after its count and before the certificate's last octet
is INVALID_CERTIFICATE, one that ends anywhere else INVALID_INPUT; the whole frame, sent last, is ACCEPT (so a station that
refused the cuts for a reason of its own state is caught too)."""

from __future__ import annotations

from collections.abc import Iterator

from ..model import Case, Step
from .env import OPERATOR, T0, Environment
from .families import FAMILIES, rx

__all__ = ["truncation_family"]

F = "truncation"


BAD_INPUT = "REJECT INVALID_INPUT"
BAD_CERT = "REJECT INVALID_CERTIFICATE"


def truncation_family(env: Environment) -> Iterator[Case]:
    t = T0

    def cuts(frame: bytes, span: range, expect: str, where: str) -> tuple[Step, ...]:
        steps = [rx(frame[:cut], t, f"the frame cut after {cut} of its {len(frame)} octets ({where})", expect=expect) for cut in span]
        return (*steps, rx(frame, t, "the whole frame", expect="ACCEPT OK"))

    digest = env.beacon(OPERATOR, t, 1)
    yield Case("SEC-002-w", F, ("SEC-002",),
               "a digest-signed beacon cut after each of its octets: INVALID_INPUT every time; whole, ACCEPT",
               cuts(digest, range(len(digest)), BAD_INPUT, "digest signer"), ("rx.beacon",))

    cert = env.credentials[OPERATOR].certificate.coer
    signed = env.beacon(OPERATOR, t, 1, signer="certificate")
    start = signed.index(cert)  # the signer: 81 (certificate), 01 01 (a list of one), then the certificate
    assert signed[start - 3:start] == b"\x81\x01\x01" and signed.count(cert) == 1
    end = start + len(cert)
    yield Case("SEC-002-x", F, ("SEC-002",),
               "a certificate-signed beacon cut before its certificate list's count ends: INVALID_INPUT; whole, ACCEPT",
               cuts(signed, range(start), BAD_INPUT, "before the certificates"), ("rx.beacon",))
    yield Case("SEC-002-y", F, ("SEC-002", "PKI-001"),
               "a certificate-signed beacon cut after its certificate list's count and before the certificate's last "
               "octet: INVALID_CERTIFICATE; whole, ACCEPT",
               cuts(signed, range(start, end), BAD_CERT, "inside the carried certificate"), ("rx.beacon",))
    yield Case("SEC-002-z", F, ("SEC-002",),
               "a certificate-signed beacon cut after its certificate, in the signature: INVALID_INPUT; whole, ACCEPT",
               cuts(signed, range(end, len(signed)), BAD_INPUT, "after the certificate"), ("rx.beacon",))


FAMILIES[F] = truncation_family
