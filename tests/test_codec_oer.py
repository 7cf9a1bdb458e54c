"""The canonical OER codec of the security envelope [ENC-001]: prefix decoding
reports the octets a value used, and defaults that asn1tools compiles too
short (a named-bit BIT STRING DEFAULT of fixed SIZE) decode to valid values."""

from __future__ import annotations

import pytest

from v2vproto import codec
from v2vproto.security.pki import build_pki


@pytest.fixture(scope="module")
def pki():
    return build_pki(n_aircraft=1)


@pytest.fixture(scope="module")
def certificate_octets(pki) -> bytes:
    (ticket,) = pki.aircraft.values()
    return ticket.certificate.coer


@pytest.mark.rule("ENC-001", "ENC-003")
def test_oer_prefix_decode_reports_the_octets_used(certificate_octets):
    sec = codec.security()
    value, used = sec.decode_prefix("Certificate", certificate_octets + b"\xff\x00trailing")
    assert used == len(certificate_octets)
    assert sec.encode("Certificate", value) == certificate_octets
    with pytest.raises(codec.DecodeError) as info:
        sec.decode("Certificate", certificate_octets + b"\x00")
    assert info.value.rule == "ENC-003"


def test_named_bit_default_of_fixed_size_decodes_as_eight_bits(pki):
    # The authorization CA's certIssuePermissions omit eeType (canonical COER
    # leaves out a value equal to its DEFAULT {app}); it must decode to the
    # 8-bit value '10000000'B, not asn1tools' 1-bit one.
    value = codec.security().decode("Certificate", pki.aa.certificate.coer)
    issuer_side = value["toBeSigned"]
    def defaults(obj):
        if isinstance(obj, dict):
            for k, v in obj.items():
                if k == "eeType":
                    yield v
                yield from defaults(v)
        elif isinstance(obj, (list, tuple)):
            for v in obj:
                yield from defaults(v)

    found = list(defaults(issuer_side))
    assert found and all(v == (b"\x80", 8) for v in found)
