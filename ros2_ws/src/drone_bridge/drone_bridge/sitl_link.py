"""The SITL's radio: a pymavlink connection with fault injection (loss, delay and duplication in
each direction) and the MAVLink 2 signing policy (sign everything sent; accept only signed
messages, apart from heartbeats, and report what was rejected). As the signing spec asks, the
timestamps are persisted (our own, and the last one accepted from each stream), so a packet
captured before a restart is refused after it.

Outgoing faults sit between pymavlink's encoder and the socket (the link stands in for
`mav.file`), so a dropped packet still used its sequence number, as on a real radio.
"""
from __future__ import annotations

import json
import logging
import os
import random
import socket
import time
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from osm_map_server.safe_json import read_json

if TYPE_CHECKING:
    from pymavlink import mavutil

log = logging.getLogger("drone-sitl")

UNSIGNED_ALLOWED = {mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_RADIO_STATUS}
MAX_MESSAGES_PER_POLL = 200
SIGNING_EPOCH = 1420070400  # 1 January 2015, where MAVLink signing timestamps start


@dataclass(frozen=True)
class Faults:
    """Link impairments: probabilities per packet, delay in seconds one way."""

    loss_in: float = 0.0
    loss_out: float = 0.0
    duplicate: float = 0.0
    delay: float = 0.0
    seed: int | None = None


@dataclass
class LinkStats:
    sent: int = 0
    dropped_out: int = 0
    received: int = 0
    dropped_in: int = 0
    duplicated: int = 0
    rejected_unsigned: int = 0
    rejected_bad_signature: int = 0

    def __str__(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in vars(self).items())


def load_signing_state(path: str) -> dict:
    """Saved signing timestamps ({} when there are none or the file is unreadable): the link's
    own timestamp (10 us units since 2015) and {(link, system, component): last accepted}."""
    try:
        with open(path, "rb") as saved:
            state = read_json(saved.read(), path)
        streams = {(int(a), int(b), int(c)): int(ts) for a, b, c, ts in state["streams"]}
        return {"timestamp": int(state["timestamp"]), "streams": streams}
    except FileNotFoundError:
        return {}
    except (OSError, ValueError, KeyError, TypeError) as error:
        log.warning("signing: ignoring unreadable timestamp store %s: %s", path, error)
        return {}


class FaultyLink:
    """Wraps a mavutil connection; `poll()` returns the messages that got through."""

    def __init__(self, conn: mavutil.mavfile, faults: Faults,
                 clock: Callable[[], float] = time.monotonic):
        self.conn = conn
        self.faults = faults
        self.clock = clock
        self.stats = LinkStats()
        self._rng = random.Random(faults.seed)
        self._outgoing: deque[tuple[float, bytes]] = deque()
        self._incoming: deque[tuple[float, mavlink.MAVLink_message]] = deque()
        self._rejections: list[str] = []
        self._bad_signatures_seen = 0
        self._store: str | None = None
        self._last_saved = 0.0
        conn.mav.file = self  # every mav.*_send() now goes through write()

    @property
    def mav(self) -> mavlink.MAVLink:
        return self.conn.mav

    def setup_signing(self, key: bytes, store: str | None = None) -> None:
        """Sign what we send; accept unsigned (or badly signed) messages only if harmless.
        With a `store`, carry on from the timestamps saved there (never earlier than now)."""
        self._store = store
        saved = load_signing_state(store) if store else {}
        now = int((max(time.time(), SIGNING_EPOCH) - SIGNING_EPOCH) * 100_000)
        self.conn.setup_signing(key, sign_outgoing=True,
                                allow_unsigned_callback=self._allow_unsigned,
                                initial_timestamp=max(now, saved.get("timestamp", 0)))
        self.conn.mav.signing.stream_timestamps.update(saved.get("streams", {}))
        self.save_signing_state()

    def save_signing_state(self) -> None:
        """Write the signing timestamps to the store (at start, shutdown, reboot and every
        minute: the spec's "at least once a minute")."""
        signing = self.conn.mav.signing
        self._last_saved = self.clock()
        if self._store is None or signing.secret_key is None:
            return
        state = {"timestamp": signing.timestamp,
                 "streams": [[*key, ts] for key, ts in signing.stream_timestamps.items()]}
        try:
            os.makedirs(os.path.dirname(os.path.abspath(self._store)), exist_ok=True)
            tmp = f"{self._store}.tmp"
            with open(tmp, "w") as out:
                json.dump(state, out)
            os.replace(tmp, self._store)
        except OSError as error:
            log.warning("signing: cannot save timestamps to %s: %s", self._store, error)

    def save_signing_state_due(self) -> None:
        if self._store is not None and self.clock() - self._last_saved >= 60.0:
            self.save_signing_state()

    def _allow_unsigned(self, mav: mavlink.MAVLink, msg_id: int) -> bool:
        bad_signature = mav.signing.badsig_count > self._bad_signatures_seen
        self._bad_signatures_seen = mav.signing.badsig_count
        if msg_id in UNSIGNED_ALLOWED:
            return True
        if bad_signature:
            self.stats.rejected_bad_signature += 1
        else:
            self.stats.rejected_unsigned += 1
        name = mavlink.mavlink_map[msg_id].msgname if msg_id in mavlink.mavlink_map else str(msg_id)
        self._rejections.append(f"{'badly signed' if bad_signature else 'unsigned'} {name}")
        return False

    def take_rejections(self) -> list[str]:
        """Descriptions of messages refused for their signature since the last call."""
        rejections, self._rejections = self._rejections, []
        return rejections

    def write(self, buf: bytes) -> None:
        """Called by pymavlink for every packet we send."""
        copies = 0 if self._rng.random() < self.faults.loss_out else 1
        if copies and self._rng.random() < self.faults.duplicate:
            copies = 2
            self.stats.duplicated += 1
        if not copies:
            self.stats.dropped_out += 1
        for _ in range(copies):
            if self.faults.delay > 0:
                self._outgoing.append((self.clock() + self.faults.delay, bytes(buf)))
            else:
                self._send_now(buf)

    def _send_now(self, buf: bytes) -> None:
        try:
            self.conn.write(buf)
            self.stats.sent += 1
        except OSError as error:  # peer gone (TCP) or unreachable (UDP): like a radio, carry on
            log.debug("send failed: %s", error)

    def flush(self) -> None:
        """Send the delayed packets that are due."""
        now = self.clock()
        while self._outgoing and self._outgoing[0][0] <= now:
            self._send_now(self._outgoing.popleft()[1])

    def _drop_closed_tcp_peer(self) -> None:
        """pymavlink's tcpin never notices an orderly close (select keeps firing on EOF), so
        look for it here and go back to listening for the next client."""
        port = getattr(self.conn, "port", None)
        if not hasattr(self.conn, "listen") or port is None:
            return
        try:
            closed = port.recv(1, socket.MSG_PEEK) == b""
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            closed = True
        if closed:
            log.info("TCP client disconnected; listening again")
            port.close()
            self.conn.port = None
            self.conn.fd = self.conn.listen.fileno()

    def poll(self) -> list[mavlink.MAVLink_message]:
        """Read what arrived; drop, duplicate or delay it as configured."""
        now = self.clock()
        self._drop_closed_tcp_peer()
        for _ in range(MAX_MESSAGES_PER_POLL):
            msg = self.conn.recv_msg()
            if msg is None:
                break
            if msg.get_type() == "BAD_DATA":
                continue
            if self._rng.random() < self.faults.loss_in:
                self.stats.dropped_in += 1
                continue
            self.stats.received += 1
            copies = 2 if self._rng.random() < self.faults.duplicate else 1
            self.stats.duplicated += copies - 1
            for _ in range(copies):
                self._incoming.append((now + self.faults.delay, msg))
        ready = []
        while self._incoming and self._incoming[0][0] <= now:
            ready.append(self._incoming.popleft()[1])
        return ready

    def wait(self, timeout: float) -> None:
        """Sleep until data arrives or `timeout` passes, shortened for pending delayed packets."""
        for queue in (self._outgoing, self._incoming):
            if queue:
                timeout = min(timeout, max(0.0, queue[0][0] - self.clock()))
        self.conn.select(timeout)
