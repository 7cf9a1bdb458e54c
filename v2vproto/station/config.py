"""The reference station's configuration: every number a rule of
spec/station.md uses, with its default and the rule that uses it.

Units: every instant the station API takes or returns is a Time64 (TAI
microseconds since 2004-01-01, the IEEE 1609.2 epoch); every *duration* here is
in milliseconds (the ``_ms`` suffix), as the spec states them, and is converted
to microseconds once, in :attr:`StationConfig.us`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..security.envelope import DEFAULT_PSID

__all__ = ["DEFAULT_CONFIG", "StationConfig"]

_MS = 1000


@dataclass(frozen=True)
class _Micros:
    """The durations of a config in microseconds (derived, not configurable)."""

    future_tolerance: int
    max_age_beacon: int
    max_age_coordination: int
    tactical_deadline: int
    replay_window: int
    sequence_memory: int
    proposal_timeout: int
    max_commitment_validity: int
    transaction_retention: int
    neighbor_expiry: int
    beacon_min_interval: int


@dataclass(frozen=True)
class StationConfig:
    """Configurable values of the reference station (spec/station.md, "Configurable values")."""

    # -- mode ------------------------------------------------------------------
    authenticate: bool = True  # ABL-001: False is the ablation baseline only
    psid: int = DEFAULT_PSID  # RCV-003: the PSID a frame must carry

    # -- relevance -------------------------------------------------------------
    future_tolerance_ms: int = 100  # RLV-001
    max_age_beacon_ms: int = 1000  # RLV-002
    # RLV-002; longer than proposal_timeout_ms so a late ABORT / CLEAR of a long
    # commitment is still relevant (an older PROPOSE expires at the next timer, LIF-005)
    max_age_coordination_ms: int = 2000

    # -- replay and sequence ---------------------------------------------------
    replay_window_ms: int = 2000  # RPL-003: >= both maximum ages
    replay_per_sender: int = 128  # RPL-004
    max_senders: int = 1024  # RPL-004, SEQ-004
    sequence_memory_ms: int = 10_000  # SEQ-004

    # -- lifecycle -------------------------------------------------------------
    proposal_timeout_ms: int = 1000  # LIF-005
    max_commitment_validity_ms: int = 30_000  # LIF-011, TX-004
    transaction_retention_ms: int = 60_000  # LIF-008
    max_transactions: int = 4096  # LIF-012

    # -- belief ----------------------------------------------------------------
    neighbor_expiry_ms: int = 3000  # BEL-002
    max_neighbors: int = 1024  # BEL-003

    # -- degrade ---------------------------------------------------------------
    tactical_deadline_ms: int = 250  # DEG-001: generation to receipt, end to end
    max_horizontal_protection_level_dm: int = 500  # DEG-002: 50 m
    max_vertical_protection_level_dm: int = 750  # DEG-002: 75 m
    max_horizontal_accuracy_dm: int = 300  # DEG-005: 30 m
    max_vertical_accuracy_dm: int = 450  # DEG-005: 45 m
    max_speed_accuracy_cms: int = 500  # DEG-005: 5 m/s
    min_track_quality_pct: int = 50  # DEG-004
    min_intent_confidence_pct: int = 50  # DEG-004
    # DEG-006: authority factor per cause (the verdict's factor is their product)
    factor_past_deadline: float = 0.5
    factor_low_integrity: float = 0.25
    factor_spoofing_suspected: float = 0.0
    factor_low_confidence: float = 0.5
    factor_low_accuracy: float = 0.5

    # -- send side -------------------------------------------------------------
    beacon_min_interval_ms: int = 50  # TX-001: at most 20 Hz
    beacon_validity_ms: int = 1000  # TX-003: validityMs when the state gives none
    certificate_period_ms: int = 1000  # TX-005 (SEC-022)

    # chain length is the trust store's (TrustStore.max_chain_length, PKI-025)

    us: _Micros = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in (
            "future_tolerance_ms",
            "max_age_beacon_ms",
            "max_age_coordination_ms",
            "replay_window_ms",
            "sequence_memory_ms",
            "proposal_timeout_ms",
            "max_commitment_validity_ms",
            "transaction_retention_ms",
            "neighbor_expiry_ms",
            "tactical_deadline_ms",
            "beacon_min_interval_ms",
            "certificate_period_ms",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0")
        for name in ("replay_per_sender", "max_senders", "max_transactions", "max_neighbors", "beacon_validity_ms"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1")
        # TX-001: 10 Hz always allowed on an idle channel (at most 100 ms), and
        # never two beacons at one instant (SEQ-003 would make the second useless)
        if not 1 <= self.beacon_min_interval_ms <= 100:
            raise ValueError("beacon_min_interval_ms must be within 1..100 [TX-001]")
        # RPL-003: a frame that still passes relevance must still be remembered.
        if self.replay_window_ms < max(self.max_age_beacon_ms, self.max_age_coordination_ms):
            raise ValueError("replay_window_ms must be at least the largest maximum age [RPL-003]")
        object.__setattr__(
            self,
            "us",
            _Micros(
                future_tolerance=self.future_tolerance_ms * _MS,
                max_age_beacon=self.max_age_beacon_ms * _MS,
                max_age_coordination=self.max_age_coordination_ms * _MS,
                tactical_deadline=self.tactical_deadline_ms * _MS,
                replay_window=self.replay_window_ms * _MS,
                sequence_memory=self.sequence_memory_ms * _MS,
                proposal_timeout=self.proposal_timeout_ms * _MS,
                max_commitment_validity=self.max_commitment_validity_ms * _MS,
                transaction_retention=self.transaction_retention_ms * _MS,
                neighbor_expiry=self.neighbor_expiry_ms * _MS,
                beacon_min_interval=self.beacon_min_interval_ms * _MS,
            ),
        )

    def max_age_us(self, kind: str) -> int:
        """The maximum age of a message class [RLV-002]."""
        return self.us.max_age_beacon if kind == "beacon" else self.us.max_age_coordination


DEFAULT_CONFIG = StationConfig()
