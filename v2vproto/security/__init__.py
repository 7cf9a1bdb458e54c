"""The v2vproto security layer: an IEEE 1609.2 profile (spec/security.md).

* :mod:`.envelope` -- sign and parse the signed envelope (Ieee1609Dot2Data);
* :mod:`.certificates` -- explicit certificates, credentials;
* :mod:`.trust` -- trust store, chain validation, frame verification;
* :mod:`.pki` -- deterministic test PKI on disk;
* :mod:`.signer` -- signer inclusion policy;
* :mod:`.ssp` -- the SSP bitmap of coordination functions;
* :mod:`.time` -- Time64 / Time32 and the leap-second table;
* :mod:`.crypto` -- the 1609.2 ECDSA computation and HashedIds.
"""

from __future__ import annotations

from .certificates import Certificate, Credential, IssuePermission, group_permissions, issue_certificate
from .crypto import DETERMINISTIC_SIGNING, hashed_id3, hashed_id8, signing_input
from .envelope import (
    DEFAULT_PSID,
    DEFAULT_PSID_PENCODED,
    Location,
    SignatureValue,
    SignedFrame,
    encode_psid_p,
    parse_envelope,
    sign_data,
    verify_signature,
)
from .errors import CertificateError, EnvelopeError, SecurityError
from .pki import PkiError, PkiInfo, init_pki, load_ca_credential, load_credential, load_manifest
from .signer import SignerInclusionPolicy
from .ssp import FUNCTIONS, OPERATOR_FUNCTIONS, make_ssp, ssp_functions, ssp_permits
from .time import LEAP_SECONDS, now_time64, time64_to_ms, time64_to_unix, unix_to_time64
from .trust import DEFAULT_MAX_CHAIN_LENGTH, ChainResult, TrustStore, Verdict

__all__ = [
    "DEFAULT_MAX_CHAIN_LENGTH",
    "DEFAULT_PSID",
    "DEFAULT_PSID_PENCODED",
    "DETERMINISTIC_SIGNING",
    "FUNCTIONS",
    "LEAP_SECONDS",
    "OPERATOR_FUNCTIONS",
    "Certificate",
    "CertificateError",
    "ChainResult",
    "Credential",
    "EnvelopeError",
    "IssuePermission",
    "Location",
    "PkiError",
    "PkiInfo",
    "SecurityError",
    "SignatureValue",
    "SignedFrame",
    "SignerInclusionPolicy",
    "TrustStore",
    "Verdict",
    "encode_psid_p",
    "group_permissions",
    "hashed_id3",
    "hashed_id8",
    "init_pki",
    "issue_certificate",
    "load_ca_credential",
    "load_credential",
    "load_manifest",
    "make_ssp",
    "now_time64",
    "parse_envelope",
    "sign_data",
    "signing_input",
    "ssp_functions",
    "ssp_permits",
    "time64_to_ms",
    "time64_to_unix",
    "unix_to_time64",
    "verify_signature",
]
