"""The station beside a small model, with several senders (hypothesis
``RuleBasedStateMachine``), and the spec artefacts that must stay current.

Invariants: with authentication on, nothing whose signature fails is ever
accepted or degraded; terminal transactions never change; memory stays
within its bounds.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

from v2vproto.reasons import Outcome, Reason
from v2vproto.security.pki import build_pki
from v2vproto.security.trust import TrustStore
from v2vproto.station import TERMINAL, ReferenceStation, StationConfig, TxState
from tests.conftest import MS, PKI_START, T0, FrameFactory, tamper_signature

ROOT = Path(__file__).resolve().parent.parent
SENDERS = (1001, 1002, 1003)
_PKI = None


def _pki():
    global _PKI
    if _PKI is None:
        _PKI = build_pki(station_ids=SENDERS, operators=[1001], start=PKI_START)
    return _PKI


class StationVersusModel(RuleBasedStateMachine):
    """Model: per transaction (initiator, txid) its state and who committed;
    per sender the last coordination sequence; the set of accepted keys."""

    @initialize()
    def setup(self):
        pki = _pki()
        store = TrustStore()
        store.add_anchor(pki.root.certificate)
        for cred in [pki.aa, *pki.aircraft.values()]:
            store.add_certificate(cred.certificate)
        self.station = ReferenceStation(StationConfig(), store)
        self.frames = FrameFactory(pki)  # type: ignore[arg-type]
        self.now = T0
        self.model: dict[tuple[int, int], dict] = {}
        self.terminal_seen: dict[tuple[int, int], object] = {}
        self.sent: list[bytes] = []

    def _send(self, frame, genuine=True):
        v = self.station.receive(frame, self.now)
        if genuine and v.accepted:
            self.sent.append(frame)
        return v

    @rule(dt=st.integers(0, 400))
    def advance(self, dt):
        self.now += dt * MS
        for ev in self.station.handle_timer(self.now):
            if type(ev).__name__ == "InteractionExpired":
                m = self.model[ev.key]
                assert m["state"] in ("PROPOSED", "COMMITTED")
                m["state"] = "EXPIRED"
        for key, m in self.model.items():  # the model's timers
            if m["state"] == "PROPOSED" and self.now >= min(m["gen"] + 1000 * MS, m["end"]):
                m["state"] = "EXPIRED"
            if m["state"] == "COMMITTED" and self.now >= m["end"]:
                m["state"] = "EXPIRED"

    @rule(initiator=st.sampled_from(SENDERS), txid=st.integers(0, 3), others=st.sets(st.sampled_from(SENDERS), min_size=1))
    def propose(self, initiator, txid, others):
        parts = (initiator, *sorted(others - {initiator}))
        if len(parts) == 1:
            parts = (initiator, next(s for s in SENDERS if s != initiator))
        window = (self.now // MS, self.now // MS + 2000)
        v = self._send(self.frames.coordination("propose", sender=initiator, txid=txid, participants=parts, at=self.now, window=window))
        key = (initiator, txid)
        if key in self.model:
            assert v.reason is Reason.TRANSACTION_ID_REUSED
        else:
            assert v.outcome is Outcome.ACCEPT, v
            self.model[key] = {"state": "PROPOSED", "parts": parts, "committed": set(), "gen": self.now, "end": (window[1] + 1) * MS, "window": window}

    def _existing(self, data):
        keys = sorted(self.model)
        return data.draw(st.sampled_from(keys)) if keys else None

    @precondition(lambda self: self.model)
    @rule(data=st.data(), sender=st.sampled_from(SENDERS), lifecycle=st.sampled_from(["commit", "abort", "clear"]))
    def step(self, data, sender, lifecycle):
        key = self._existing(data)
        m = self.model[key]
        v = self._send(
            self.frames.coordination(lifecycle, sender=sender, initiator=key[0], txid=key[1], participants=m["parts"], at=self.now, window=m["window"])
        )
        state, init = m["state"], key[0]
        if sender not in m["parts"]:  # an outsider: MSG-030 (sender among participants) or LIF-003
            assert v.outcome is Outcome.REJECT and v.reason in (Reason.INCONSISTENT_PAYLOAD, Reason.NOT_A_PARTICIPANT)
            return
        if state == "EXPIRED" or self.now > m["window"][1] * MS:
            assert v.outcome is Outcome.REJECT
            return
        if lifecycle == "commit":
            ok = state == "PROPOSED" and sender != init and sender not in m["committed"]
        elif lifecycle == "abort":
            ok = state == "PROPOSED" or state == "COMMITTED"
        else:
            ok = state == "COMMITTED"
        if ok:
            assert v.accepted, (v, state, sender, lifecycle)
            if lifecycle == "commit":
                m["committed"].add(sender)
                if m["committed"] >= set(m["parts"]) - {init}:
                    m["state"] = "COMMITTED"
            else:
                m["state"] = "ABORTED" if lifecycle == "abort" else "CLEARED"
        else:
            assert v.outcome is Outcome.REJECT, (v, state, sender, lifecycle)

    @precondition(lambda self: self.sent)
    @rule(data=st.data())
    def replay_or_forge(self, data):
        frame = data.draw(st.sampled_from(self.sent))
        forged = data.draw(st.booleans())
        v = self.station.receive(tamper_signature(frame) if forged else frame, self.now)
        assert v.outcome is Outcome.REJECT  # a replay, a stale frame or a forgery

    @rule(sender=st.sampled_from(SENDERS), forged=st.booleans())
    def beacon(self, sender, forged):
        frame = self.frames.beacon(sender, at=self.now)
        v = self._send(tamper_signature(frame) if forged else frame, genuine=not forged)
        if forged:
            assert v.outcome is Outcome.REJECT
        else:
            assert v.accepted

    @invariant()
    def states_agree_and_terminals_never_change(self):
        if not hasattr(self, "station"):
            return
        actual = self.station.transactions()
        for key, m in self.model.items():
            assert actual[key].state.value == m["state"], (key, actual[key], m)
            if actual[key].state in TERMINAL:
                if key in self.terminal_seen:
                    assert self.terminal_seen[key] == actual[key]
                self.terminal_seen[key] = actual[key]
            assert actual[key].committed == m["committed"]

    @invariant()
    def memory_is_bounded(self):
        if hasattr(self, "station"):
            mem = self.station.memory()
            assert mem["replay_senders"] <= len(SENDERS) and mem["neighbors"] <= len(SENDERS)


StationVersusModel.TestCase.settings = settings(
    max_examples=40, stateful_step_count=30, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
TestStationVersusModel = pytest.mark.rule("LIF-001", "LIF-004", "LIF-005", "LIF-006", "LIF-007", "LIF-009", "RPL-001", "TRU-005")(
    StationVersusModel.TestCase
)


@pytest.mark.rule("LIF-001")
def test_the_rendered_lifecycle_diagram_is_current():
    result = subprocess.run([sys.executable, str(ROOT / "tools" / "lifecycle_diagram.py"), "--check"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_the_spec_registry_table_lists_every_reason_with_its_code():
    text = (ROOT / "spec" / "station.md").read_text(encoding="utf-8")
    for reason in Reason:
        assert f"| {reason.value} | {reason.name} |" in text, reason


def test_the_spec_states_the_configured_defaults():
    import dataclasses

    text = (ROOT / "spec" / "station.md").read_text(encoding="utf-8")
    cfg = StationConfig()
    for f in dataclasses.fields(cfg):
        if not f.init or f.name == "psid":
            continue
        value = getattr(cfg, f.name)
        shown = str(value).lower() if isinstance(value, bool) else str(value)
        assert f"| `{f.name}` | {shown}" in text, f.name
