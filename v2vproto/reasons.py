"""The one registry of verdict reason codes.

Every verdict the reference station gives, every answer in the IUT adapter
protocol, every report and the spec's registry table (spec/station.md) use
these codes.  Names follow the IEEE 1609.2 security-services result codes
where one fits (parsing, certificate chain, crypto, consistency, relevance,
replay) and add the protocol's own.  Values are stable: append, never renumber.
"""

from __future__ import annotations

import enum

__all__ = ["Outcome", "Reason"]


class Outcome(enum.Enum):
    """The three verdict classes [GEN-002]."""

    ACCEPT = "ACCEPT"
    DEGRADE = "DEGRADE"
    REJECT = "REJECT"


class Reason(enum.IntEnum):
    # -- success -------------------------------------------------------------
    OK = 0

    # -- parsing (1xx) ---------------------------------------------------------
    INVALID_INPUT = 100  # envelope does not decode, trailing bytes, bad framing
    UNSUPPORTED_PROTOCOL_VERSION = 101  # 1609.2 or application version unknown
    INVALID_PAYLOAD = 102  # application PDU does not decode
    UNSUPPORTED_CONTENT_TYPE = 103  # not signedData, unsupported hash or curve
    INCONSISTENT_PAYLOAD = 104  # payload fields contradict each other or the header

    # -- certificates and trust (2xx) -----------------------------------------
    CERTIFICATE_NOT_FOUND = 200
    CHAIN_ENDED_AT_UNTRUSTED_ROOT = 201
    CHAIN_WAS_TOO_LONG = 202
    INCONSISTENT_CHAIN_PERMISSIONS = 203
    INCONSISTENT_CHAIN_VALIDITY = 204
    CERTIFICATE_NOT_YET_VALID = 205  # consistencyFutureCertificateAtGenerationTime
    CERTIFICATE_EXPIRED = 206  # consistencyExpiredCertificateAtGenerationTime
    UNAUTHORIZED_PSID = 207  # consistencyUnauthorizedPSID
    CRYPTO_VERIFICATION_FAILURE = 208
    INVALID_CERTIFICATE = 209  # certificate does not decode or breaks the profile
    STATION_CERTIFICATE_MISMATCH = 210  # message's station ID not bound to the signer
    FUNCTION_NOT_PERMITTED_BY_SSP = 211

    # -- relevance and replay (3xx) -------------------------------------------
    GENERATION_TIME_TOO_FAR_IN_PAST = 300
    GENERATION_TIME_TOO_FAR_IN_FUTURE = 301
    EXPIRY_TIME_IN_PAST = 302
    EXPIRY_TIME_BEFORE_GENERATION_TIME = 303  # internalConsistencyExpiryTimeBeforeGenerationTime
    REPLAYED_SPDU = 304

    # -- protocol semantics (4xx) ---------------------------------------------
    SEQUENCE_REGRESSION = 400
    OUT_OF_ORDER_BEACON = 401  # accepted, but older than belief: not used to update it
    UNKNOWN_TRANSACTION = 402
    NOT_A_PARTICIPANT = 403
    INVALID_LIFECYCLE_TRANSITION = 404
    TRANSACTION_ID_REUSED = 405
    TRANSACTION_EXPIRED = 406
    UNSIGNED_NOT_ALLOWED = 407

    # -- degrade (5xx): authentic and valid, accepted with reduced authority --
    DEGRADED_PAST_DEADLINE = 500
    DEGRADED_LOW_INTEGRITY = 501
    DEGRADED_SPOOFING_SUSPECTED = 502
    DEGRADED_LOW_CONFIDENCE = 503
    DEGRADED_LOW_ACCURACY = 504

    # -- appended by the reference station (spec/station.md) -----------------
    COMMITMENT_VALIDITY_TOO_LONG = 408  # validity window longer than the configured bound
    TRANSACTION_TABLE_FULL = 409  # no room for a new transaction (none terminal to evict)

    # -- send side (6xx): local errors of the station's own transmit path -----
    BEACON_RATE_EXCEEDED = 600  # a beacon sooner than the minimum interval after the last
    NO_CREDENTIAL = 601  # the station has no signing credential
