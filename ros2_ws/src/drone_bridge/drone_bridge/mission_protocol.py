"""The MAVLink Mission Protocol, client side (https://mavlink.io/en/services/mission.html).

Upload, download, clear and set-current over a pymavlink connection; no ROS, so the `bridge`
node and the `drone-mission` CLI share it. Built to the spec and to ArduPilot's behaviour:
- the vehicle pulls items: we answer MISSION_REQUEST_INT (PX4) and the older MISSION_REQUEST
  (ArduPilot) alike with MISSION_ITEM_INT, in whatever order and as often as asked;
- on silence we resend the last message (MISSION_COUNT, or the last item) after a timeout
  adapted to the measured round trip: early on a fast link, later on a slow one, never past the
  spec's per-message timeout (1.5 s); we only give up after the spec's budget, (retries + 1) x
  the per-message (1.5 s) or per-item (250 ms) timeout, or x the round-trip timeout where the
  link is slower than that, since the last progress; while the vehicle is still heard (its
  telemetry keeps arriving) a lossy link is not a dead one, and the budget stretches up to
  LIVE_LINK_BUDGETS times (40% loss each way fails 5 retries 7% of the time per message);
- ArduPilot answers a duplicate item with MISSION_ACK MAV_MISSION_INVALID_SEQUENCE and keeps the
  transfer open, so that ack is not fatal mid-upload; it also tells us that the vehicle holds
  the item we resent, i.e. its request for the next one was lost, which we answer at once
  instead of waiting for its 250 ms re-request; every other error ack fails by its name;
- verification downloads the mission and compares it, skipping item 0 (home), which ArduPilot
  overwrites. (The MISSION_ACK opaque_id of newer MAVLink is not in pymavlink 2.4.50's
  dialects, so the download is the check.)
- a failed transfer restarts from MISSION_COUNT (upload_verified), which is how a vehicle that
  rebooted mid-upload gets the whole mission;
- one client per mission type: the flight plan (MAV_MISSION_TYPE_MISSION, where ArduPilot keeps
  home in item 0) and the geofence (MAV_MISSION_TYPE_FENCE, vertices and circles).
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402  (MAVLINK20 must be set first)

from drone_bridge.mission import MissionItem  # noqa: E402

mavlink = mavutil.mavlink
MISSION_TYPE_MISSION = mavlink.MAV_MISSION_TYPE_MISSION
MISSION_TYPE_FENCE = mavlink.MAV_MISSION_TYPE_FENCE
# What ArduPilot answers to items that arrive after an upload ended (late duplicates of a
# lossy transfer): not about the exchange in progress, so never fatal to it.
_STRAY_ITEM_ACKS = {mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_ERROR,
                    mavlink.MAV_MISSION_INVALID_SEQUENCE}
_RETRYABLE_RESULTS = {mavlink.MAV_MISSION_ERROR, mavlink.MAV_MISSION_INVALID_SEQUENCE,
                      mavlink.MAV_MISSION_OPERATION_CANCELLED, mavlink.MAV_MISSION_DENIED}


LIVE_LINK_BUDGETS = 4  # how many budgets a transfer may take while the vehicle is still heard


class MissionError(RuntimeError):
    """A mission transfer failed; `retryable` says whether starting over may succeed."""

    retryable = True
    # Every item went out but the final ACCEPTED ack never came (it may have been lost):
    # reading the mission back settles whether the upload in fact completed.
    maybe_complete = False


class MissionTimeout(MissionError):
    """The vehicle went silent for longer than the retry budget."""


class MissionRejected(MissionError):
    """The vehicle answered with an error MISSION_ACK; `result` is its MAV_MISSION_RESULT."""

    def __init__(self, result: int, during: str):
        self.result = result
        self.result_name = mission_result_name(result)
        self.retryable = result in _RETRYABLE_RESULTS
        super().__init__(f"{during}: vehicle answered {self.result_name}")


class MissionMismatch(MissionError):
    """The mission read back differs from the one uploaded."""


def mission_result_name(result: int) -> str:
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name if entry else f"MAV_MISSION_RESULT({result})"


@dataclass(frozen=True)
class Timing:
    """Spec defaults: 1.5 s per message, 250 ms per item, 5 retries."""

    message_timeout: float = 1.5
    item_timeout: float = 0.25
    retries: int = 5
    min_retransmit: float = 0.02  # never retransmit sooner than this, however fast the link


@dataclass
class TransferReport:
    """What a transfer took: seconds, messages resent, requests seen by kind, duplicates."""

    operation: str
    items: int
    seconds: float = 0.0
    retransmissions: int = 0
    duplicate_requests: int = 0  # requests for an item at or below the highest asked so far
    request_kinds: set[str] = field(default_factory=set)
    tolerated_acks: list[str] = field(default_factory=list)
    highest_request: int = -1  # upload: the highest item the vehicle asked for
    highest_sent: int = -1  # upload: the highest item we sent
    inferred_requests: int = 0  # upload: lost requests answered from an INVALID_SEQUENCE ack


class RttEstimator:
    """Smoothed round-trip time of a link (RFC 6298 style), to retransmit early on fast links.
    One per link: every request/answer exchange on it (mission messages, commands) may feed it."""

    def __init__(self) -> None:
        self.srtt: float | None = None
        self.rttvar = 0.0

    def sample(self, rtt: float) -> None:
        if self.srtt is None:
            self.srtt, self.rttvar = rtt, rtt / 2
        else:
            self.rttvar = 0.75 * self.rttvar + 0.25 * abs(self.srtt - rtt)
            self.srtt = 0.875 * self.srtt + 0.125 * rtt

    def timeout(self, floor: float, default: float, ceiling: float) -> float:
        """The retransmission timeout: `default` until the first sample, then the smoothed
        round trip plus four deviations, kept within [floor, ceiling]."""
        if self.srtt is None:
            return default
        return max(floor, min(ceiling, self.srtt + 4 * self.rttvar + 0.005))


class MissionClient:
    """Mission transfers with one vehicle (target system/component) over a connection."""

    def __init__(self, conn: mavutil.mavfile, target_system: int, target_component: int = 1,
                 timing: Timing = Timing(), log: Callable[[str], None] | None = None,
                 rtt: RttEstimator | None = None, mission_type: int = MISSION_TYPE_MISSION,
                 home_is_item_0: bool = True, last_heard: Callable[[], float] | None = None):
        self.conn = conn
        self._last_heard = last_heard  # monotonic time the vehicle was last heard at all
        self.mission_type = mission_type
        # ArduPilot keeps home in item 0 of the flight plan and overwrites what we send there.
        self.home_is_item_0 = home_is_item_0 and mission_type == MISSION_TYPE_MISSION
        self.target_system = target_system
        self.target_component = target_component
        self.timing = timing
        self.log = log or (lambda text: None)
        self._rtt = rtt or RttEstimator()

    # ---- plumbing ----
    def _ours(self, msg) -> bool:
        """From our vehicle, addressed to us (or broadcast), about this client's mission type."""
        if msg.get_srcSystem() != self.target_system:
            return False
        target = getattr(msg, "target_system", 0)
        if target not in (0, self.conn.mav.srcSystem):
            return False
        return getattr(msg, "mission_type", MISSION_TYPE_MISSION) == self.mission_type

    def _recv(self, types: Sequence[str], deadline: float):
        """The next of `types` from our vehicle before `deadline` (monotonic), else None."""
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            msg = self.conn.recv_match(type=list(types), blocking=True, timeout=remaining)
            if msg is not None and self._ours(msg):
                return msg

    def _retransmit_after(self, base: float) -> float:
        """Resend after the link's round-trip timeout: `base` until it is measured, never later
        than the spec's per-message timeout."""
        return self._rtt.timeout(self.timing.min_retransmit, base,
                                 max(base, self.timing.message_timeout))

    def _budget(self, base: float) -> float:
        """How long silence may last before giving up: (retries + 1) timeouts, each the spec's
        `base` or the link's round-trip timeout where that is longer."""
        return (self.timing.retries + 1) * max(base, self._retransmit_after(base))

    def _given_up(self, budget_end: float, budget: float) -> bool:
        """The budget is spent, and the vehicle has been silent for all of the last budget or
        has had LIVE_LINK_BUDGETS of them."""
        now = time.monotonic()
        if now < budget_end:
            return False
        alive = self._last_heard is not None and now - self._last_heard() < budget
        return not alive or now >= budget_end + (LIVE_LINK_BUDGETS - 1) * budget

    def _send_item(self, item: MissionItem) -> None:
        self.conn.mav.mission_item_int_send(
            self.target_system, self.target_component, item.seq, item.frame, item.command, 0,
            item.autocontinue, item.param1, item.param2, item.param3, item.param4, item.x,
            item.y, item.z, self.mission_type)

    def _exchange(self, send: Callable[[], None], types: Sequence[str], base_timeout: float,
                  accept: Callable[[object], bool], report: TransferReport, what: str):
        """Send, then wait for an accepted reply; resend on silence within the budget. An error
        MISSION_ACK instead (ArduPilot: DENIED while an upload is in progress) fails by name."""
        budget = self._budget(base_timeout)
        budget_end = time.monotonic() + budget
        resent, resends = False, 0
        while True:
            sent_at = time.monotonic()
            send()
            wait_end = sent_at + self._retransmit_after(base_timeout)
            while (msg := self._recv((*types, "MISSION_ACK"), wait_end)) is not None:
                if msg.get_type() == "MISSION_ACK" and "MISSION_ACK" not in types:
                    if msg.type not in _STRAY_ITEM_ACKS:
                        raise MissionRejected(msg.type, what)
                elif accept(msg):
                    if not resent:  # Karn: only unambiguous round trips count
                        self._rtt.sample(time.monotonic() - sent_at)
                    return msg
            if self._given_up(budget_end, budget):
                raise MissionTimeout(f"{what}: no answer after {resends} resends")
            resent, resends = True, resends + 1
            report.retransmissions += 1

    # ---- operations ----
    def upload(self, items: Sequence[MissionItem]) -> TransferReport:
        """Upload items (seq 0..n-1, item 0 = home) and wait for MISSION_ACK ACCEPTED."""
        items = list(items)
        if [item.seq for item in items] != list(range(len(items))):
            raise ValueError("mission items must be numbered 0..n-1 in order")
        report = TransferReport("upload", len(items))
        start = time.monotonic()
        try:
            self._serve_requests(items, report)
        except MissionError as exc:
            exc.maybe_complete = bool(items) and report.highest_sent == len(items) - 1
            raise
        report.seconds = time.monotonic() - start
        return report

    def _serve_requests(self, items: list[MissionItem], report: TransferReport) -> None:
        """MISSION_COUNT, then answer every request until the vehicle accepts."""
        count = len(items)
        current: int | None = None  # the item last sent; None while only MISSION_COUNT went out
        resent = False  # `current` (or the count) went out again on silence

        def send(seq: int | None) -> None:
            if seq is None:
                self.conn.mav.mission_count_send(self.target_system, self.target_component,
                                                 count, self.mission_type)
            else:
                self._send_item(items[seq])
                report.highest_sent = max(report.highest_sent, seq)

        progress_at = sent_at = time.monotonic()
        send(None)
        while True:
            timeout = self.timing.message_timeout if current is None else self.timing.item_timeout
            budget = self._budget(timeout)
            budget_end = progress_at + budget
            msg = self._recv(("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"),
                             sent_at + self._retransmit_after(timeout))
            if msg is None:
                if self._given_up(budget_end, budget):
                    where = "MISSION_COUNT" if current is None else f"item {current}"
                    raise MissionTimeout(f"upload: vehicle silent after {where} "
                                         f"({report.retransmissions} resends)")
                send(current)
                sent_at, resent = time.monotonic(), True
                report.retransmissions += 1
            elif msg.get_type() == "MISSION_ACK":
                if msg.type == mavlink.MAV_MISSION_ACCEPTED:
                    if count == 0 or report.highest_sent == count - 1:
                        return
                    continue  # a stale ack from an earlier transfer
                if msg.type != mavlink.MAV_MISSION_INVALID_SEQUENCE or current is None:
                    raise MissionRejected(msg.type, _refused_what(items, current))
                report.tolerated_acks.append(mission_result_name(msg.type))
                if resent and current + 1 < count:
                    # A resent `current` was refused as out of sequence: the vehicle holds it
                    # (it never wants an item past the last we sent) and its request for the
                    # next one was lost. Answer that request now rather than wait for the
                    # vehicle's re-request timer (ArduPilot does not re-request after this
                    # ack); a wrong guess only earns another INVALID_SEQUENCE.
                    current += 1
                    send(current)
                    progress_at = sent_at = time.monotonic()
                    resent = False
                    report.inferred_requests += 1
            elif not 0 <= msg.seq < count:
                self.log(f"upload: vehicle asked for item {msg.seq} of {count}; ignored")
            else:
                report.request_kinds.add(msg.get_type())
                if msg.seq > report.highest_request:
                    if msg.seq == report.highest_request + 1 and not resent:
                        self._rtt.sample(time.monotonic() - sent_at)
                    report.highest_request, progress_at = msg.seq, time.monotonic()
                else:
                    report.duplicate_requests += 1
                current = msg.seq
                send(current)
                sent_at, resent = time.monotonic(), False

    def download(self) -> tuple[list[MissionItem], TransferReport]:
        """Read the vehicle's mission: MISSION_REQUEST_LIST, COUNT, one request per item."""
        report = TransferReport("download", 0)
        start = time.monotonic()
        count_msg = self._exchange(
            lambda: self.conn.mav.mission_request_list_send(
                self.target_system, self.target_component, self.mission_type),
            ("MISSION_COUNT",), self.timing.message_timeout, lambda m: True, report,
            "download: MISSION_REQUEST_LIST")
        report.items = count_msg.count
        items = []
        for seq in range(count_msg.count):
            msg = self._exchange(
                lambda seq=seq: self.conn.mav.mission_request_int_send(
                    self.target_system, self.target_component, seq, self.mission_type),
                ("MISSION_ITEM_INT", "MISSION_ITEM"), self.timing.item_timeout,
                lambda m, seq=seq: m.seq == seq, report, f"download: item {seq}")
            items.append(_item_from_message(msg))
        self.conn.mav.mission_ack_send(self.target_system, self.target_component,
                                       mavlink.MAV_MISSION_ACCEPTED, self.mission_type)
        report.seconds = time.monotonic() - start
        return items, report

    def clear(self) -> None:
        """MISSION_CLEAR_ALL, acknowledged."""
        report = TransferReport("clear", 0)
        ack = self._exchange(
            lambda: self.conn.mav.mission_clear_all_send(
                self.target_system, self.target_component, self.mission_type),
            ("MISSION_ACK",), self.timing.message_timeout, lambda m: True, report, "clear")
        if ack.type != mavlink.MAV_MISSION_ACCEPTED:
            raise MissionRejected(ack.type, "clear")

    def set_current(self, seq: int) -> None:
        """MISSION_SET_CURRENT, confirmed by a MISSION_CURRENT carrying `seq`."""
        report = TransferReport("set current", 0)
        self._exchange(
            lambda: self.conn.mav.mission_set_current_send(
                self.target_system, self.target_component, seq),
            ("MISSION_CURRENT",), self.timing.message_timeout, lambda m: m.seq == seq, report,
            f"set current {seq}")

    def verify(self, items: Sequence[MissionItem]) -> TransferReport:
        """Download and compare with what was uploaded (on ArduPilot home, item 0, is the
        vehicle's)."""
        stored, report = self.download()
        if len(stored) != len(items):
            raise MissionMismatch(f"verify: vehicle holds {len(stored)} items, "
                                  f"uploaded {len(items)}")
        first = 1 if self.home_is_item_0 else 0
        for sent, got in zip(items[first:], stored[first:]):
            if not sent.same_as(got):
                raise MissionMismatch(f"verify: item {sent.seq} reads back as {got}, "
                                      f"uploaded {sent}")
        return report

    def upload_verified(self, items: Sequence[MissionItem], attempts: int = 3
                        ) -> list[TransferReport]:
        """Upload and verify, starting over (up to `attempts` times) on retryable failures,
        e.g. a vehicle that rebooted mid-transfer. Raises the last MissionError."""
        reports: list[TransferReport] = []
        for attempt in range(1, attempts + 1):
            try:
                try:
                    reports.append(self.upload(items))
                except MissionError as exc:
                    if not exc.maybe_complete:
                        raise
                    self.log(f"upload: {exc}; every item was sent, reading the mission back")
                reports.append(self.verify(items))
                return reports
            except MissionError as exc:
                self.log(f"mission upload attempt {attempt}/{attempts} failed: {exc}")
                if not exc.retryable or attempt == attempts:
                    raise
        raise AssertionError("unreachable")


def _refused_what(items: Sequence[MissionItem], current: int | None) -> str:
    """What an error ack refused: the item just sent (the vehicle checks each on arrival)."""
    if current is None:
        return "upload: MISSION_COUNT"
    item = items[current]
    entry = mavlink.enums["MAV_CMD"].get(item.command)
    name = entry.name if entry else f"MAV_CMD({item.command})"
    return f"upload: item {current} ({name}, command {item.command}, frame {item.frame})"


def _item_from_message(msg) -> MissionItem:
    """A MissionItem from MISSION_ITEM_INT, or from the float MISSION_ITEM (degrees)."""
    if msg.get_type() == "MISSION_ITEM":
        x, y = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
    else:
        x, y = msg.x, msg.y
    return MissionItem(msg.seq, msg.command, msg.frame, x, y, msg.z, msg.param1, msg.param2,
                       msg.param3, msg.param4, msg.autocontinue)
