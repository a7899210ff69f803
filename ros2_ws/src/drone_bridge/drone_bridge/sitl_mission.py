"""The SITL's side of the MAVLink mission protocol (mavlink.io "Mission Protocol"), following
ArduPilot's MissionItemProtocol: the vehicle drives an upload by requesting items one by one
(MISSION_REQUEST in ArduPilot style, MISSION_REQUEST_INT in PX4 style), re-requests on its own
timeout, answers an item that is not the one requested with MAV_MISSION_INVALID_SEQUENCE without
giving up, aborts on a bad item, and cancels a stalled upload. Uploads are staged and replace the
stored list only when complete. Two mission types are served: the flight plan
(MAV_MISSION_TYPE_MISSION, item 0 is home) and the geofence (MAV_MISSION_TYPE_FENCE: polygon
vertices and circles, numbered from 0, as ArduPilot's AC_PolyFence_loader). Rally points and
MISSION_WRITE_PARTIAL_LIST get MAV_MISSION_UNSUPPORTED.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from drone_bridge.sitl_vehicle import (GLOBAL_FRAMES, MissionItem, Refused, Vehicle,
                                       fence_item_problem, item_problem)

log = logging.getLogger("drone-sitl")

REQUEST_STYLES = ("ardupilot", "px4")
MISSION, FENCE = mavlink.MAV_MISSION_TYPE_MISSION, mavlink.MAV_MISSION_TYPE_FENCE
SERVED_TYPES = (MISSION, FENCE)
INVALID_COORDINATE = 2**31 - 1  # beyond any latitude or longitude in degE7
FLOAT_FRAMES = {mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT}


@dataclass
class Upload:
    """An upload in progress from one GCS (system id, component id)."""

    peer: tuple[int, int]
    count: int
    mission_type: int = MISSION
    items: list[MissionItem] = field(default_factory=list)
    last_request: float = 0.0
    last_receive: float = 0.0

    @property
    def next_seq(self) -> int:
        return len(self.items)


def item_from_message(msg: mavlink.MAVLink_message) -> MissionItem:
    """A stored item from MISSION_ITEM_INT, or from the float MISSION_ITEM (degrees to degE7
    in global frames)."""
    scale = 1e7 if msg.get_type() == "MISSION_ITEM" and msg.frame in GLOBAL_FRAMES else 1.0
    return MissionItem(command=msg.command, frame=msg.frame, param1=msg.param1,
                       param2=msg.param2, param3=msg.param3, param4=msg.param4,
                       x=_coordinate(msg.x * scale), y=_coordinate(msg.y * scale), z=msg.z,
                       autocontinue=msg.autocontinue)


def _coordinate(value: float) -> int:
    """degE7 as an int; a non-finite float becomes a value no check accepts."""
    return round(value) if math.isfinite(value) else INVALID_COORDINATE


class MissionServer:
    """Answers mission-protocol messages for one vehicle over one MAVLink connection."""

    def __init__(self, mav: mavlink.MAVLink, vehicle: Vehicle, *, request_style: str = "ardupilot",
                 max_items: int = 700, item_timeout: float = 0.25, upload_timeout: float = 8.0,
                 on_item: Callable[[int], None] | None = None, seq_offset: int = 0):
        if request_style not in REQUEST_STYLES:
            raise ValueError(f"request style must be one of {REQUEST_STYLES}, "
                             f"not {request_style!r}")
        self.mav = mav
        self.vehicle = vehicle
        self.request_style = request_style
        self.max_items = max_items
        self.item_timeout = item_timeout
        self.upload_timeout = upload_timeout
        self.on_item = on_item
        # PX4 numbers a mission from its first item (seq_offset 1): the vehicle keeps
        # ArduPilot's numbering, home at 0, and the protocol's seq is one less.
        self.seq_offset = seq_offset
        self.upload: Upload | None = None
        self._completed: tuple[tuple[int, int], int] | None = None  # peer, count of last upload
        self._handlers = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request,
            "MISSION_CLEAR_ALL": self._on_clear_all,
            "MISSION_SET_CURRENT": self._on_set_current,
            "MISSION_ACK": self._on_ack,
            "MISSION_WRITE_PARTIAL_LIST": self._on_partial_write,
        }

    def handles(self, msg_type: str) -> bool:
        return msg_type in self._handlers

    def handle(self, msg: mavlink.MAVLink_message, now: float) -> None:
        """Dispatch one mission message addressed to us."""
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type not in SERVED_TYPES and msg.get_type() != "MISSION_ACK":
            log.info("refusing %s for mission type %d", msg.get_type(), mission_type)
            self._ack(msg, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
            return
        self._handlers[msg.get_type()](msg, now)

    def update(self, now: float) -> None:
        """Re-request a missing item, or cancel an upload that stalled (ArduPilot's update())."""
        up = self.upload
        if up is None:
            return
        if now - up.last_receive > self.upload_timeout:
            log.warning("mission upload timed out at item %d of %d", up.next_seq, up.count)
            self.mav.mission_ack_send(*up.peer, mavlink.MAV_MISSION_OPERATION_CANCELLED,
                                      up.mission_type)
            self.upload = None
        elif now - up.last_request > self.item_timeout:
            self._request_next(now)

    def reset(self) -> None:
        """Forget any transfer in progress (the vehicle rebooted)."""
        self.upload = None
        self._completed = None

    # ----- upload -----
    def _on_count(self, msg: mavlink.MAVLink_message, now: float) -> None:
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if self.upload is not None and self.upload.peer != peer:
            log.info("denying upload from %s: %s is uploading", peer, self.upload.peer)
            self._ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        if msg.count > self.max_items:
            self.vehicle.say(mavlink.MAV_SEVERITY_WARNING,
                             f"Only {self.max_items} items are supported")
            self._ack(msg, mavlink.MAV_MISSION_NO_SPACE)
            self.upload = None
            return
        self._completed = None
        if msg.count == 0:
            self.upload = None
            self._commit(msg, [])
            return
        log.info("%s upload of %d items from %s", _kind(msg.mission_type), msg.count, peer)
        self.upload = Upload(peer, msg.count, msg.mission_type, last_receive=now)
        self._request_next(now)

    def _on_item(self, msg: mavlink.MAVLink_message, now: float) -> None:
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        up = self.upload
        if up is None or msg.mission_type != up.mission_type:
            if self._completed == (peer, msg.seq + 1):
                self._ack(msg, mavlink.MAV_MISSION_ACCEPTED)  # our final ack was lost
            else:
                self._ack(msg, mavlink.MAV_MISSION_ERROR)
            return
        if peer != up.peer:
            self._ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        if msg.seq != up.next_seq:
            log.debug("item %d received while waiting for %d", msg.seq, up.next_seq)
            self._ack(msg, mavlink.MAV_MISSION_INVALID_SEQUENCE)
            return
        item = item_from_message(msg)
        if up.mission_type == FENCE:
            problem = fence_item_problem(item)
        else:  # ArduPilot's item 0 is the home placeholder
            problem = item_problem(item) if msg.seq + self.seq_offset > 0 else None
        if problem is not None:
            name = mavlink.enums["MAV_MISSION_RESULT"][problem].name
            log.info("rejecting %s item %d (command %d, frame %d): %s",
                     _kind(up.mission_type), msg.seq, item.command, item.frame, name)
            self._ack(msg, problem)
            self.upload = None
            return
        up.items.append(item)
        up.last_receive = now
        if self.on_item is not None:
            self.on_item(msg.seq)
        if self.upload is not up:
            return  # the item callback rebooted the vehicle
        if up.next_seq == up.count:
            self.upload = None
            self._completed = (peer, up.count)
            self._commit(msg, up.items)
        else:
            self._request_next(now)

    def _commit(self, msg: mavlink.MAVLink_message, items: list[MissionItem]) -> None:
        if msg.mission_type == FENCE:
            try:
                self.vehicle.replace_fence(items)
            except Refused as refused:
                self.vehicle.say(mavlink.MAV_SEVERITY_WARNING, refused.reason)
                self._ack(msg, mavlink.MAV_MISSION_INVALID)
                return
            log.info("fence stored: %d items", len(items))
        else:
            self.vehicle.replace_mission([self.vehicle.home_item()] * self.seq_offset + items)
            log.info("mission stored: %d items", max(0, len(items) + self.seq_offset - 1))
        self._ack(msg, mavlink.MAV_MISSION_ACCEPTED)

    def _stored(self, mission_type: int) -> list[MissionItem]:
        """The list a download reads, in protocol numbering."""
        if mission_type == FENCE:
            return self.vehicle.fence
        return self.vehicle.mission[self.seq_offset:]

    def _request_next(self, now: float) -> None:
        up = self.upload
        send = self.mav.mission_request_send if self.request_style == "ardupilot" \
            else self.mav.mission_request_int_send
        send(*up.peer, up.next_seq, up.mission_type)
        up.last_request = now

    # ----- download, clear, current -----
    def _on_request_list(self, msg: mavlink.MAVLink_message, now: float) -> None:
        if self.upload is not None:
            self._ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        self.mav.mission_count_send(msg.get_srcSystem(), msg.get_srcComponent(),
                                    len(self._stored(msg.mission_type)), msg.mission_type)

    def _on_request(self, msg: mavlink.MAVLink_message, now: float) -> None:
        """MISSION_REQUEST_INT is answered with MISSION_ITEM_INT, the deprecated MISSION_REQUEST
        with MISSION_ITEM (degrees), as ArduPilot does."""
        if self.upload is not None:
            self._ack(msg, mavlink.MAV_MISSION_DENIED)
            return
        stored = self._stored(msg.mission_type)
        if not 0 <= msg.seq < len(stored):
            self._ack(msg, mavlink.MAV_MISSION_INVALID_SEQUENCE)
            return
        home = msg.mission_type == MISSION and msg.seq + self.seq_offset == 0
        item = self.vehicle.home_item() if home else stored[msg.seq]
        current = msg.seq + self.seq_offset == self.vehicle.current
        # ArduPilot stores no frame, only "relative altitude or not": it answers with the float
        # frame numbers (3, not 6) whichever message carries the item.
        fields = (msg.get_srcSystem(), msg.get_srcComponent(), msg.seq,
                  FLOAT_FRAMES.get(item.frame, item.frame), item.command,
                  int(msg.mission_type == MISSION and current),
                  item.autocontinue,
                  item.param1, item.param2, item.param3, item.param4)
        if msg.get_type() == "MISSION_REQUEST_INT":
            self.mav.mission_item_int_send(*fields, item.x, item.y, item.z, msg.mission_type)
        else:
            if item.frame in GLOBAL_FRAMES:
                x, y = item.x * 1e-7, item.y * 1e-7
            else:
                x, y = float(item.x), float(item.y)
            self.mav.mission_item_send(*fields, x, y, item.z, msg.mission_type)

    def _on_clear_all(self, msg: mavlink.MAVLink_message, now: float) -> None:
        if self.upload is not None:
            self._ack(msg, mavlink.MAV_MISSION_ERROR)
            return
        try:
            if msg.mission_type == FENCE:
                self.vehicle.replace_fence([])
            else:
                self.vehicle.clear_mission()
        except Refused as refused:
            self.vehicle.say(mavlink.MAV_SEVERITY_WARNING, refused.reason)
            self._ack(msg, mavlink.MAV_MISSION_ERROR)
            return
        self._completed = None
        log.info("%s cleared", _kind(msg.mission_type))
        self._ack(msg, mavlink.MAV_MISSION_ACCEPTED)

    def _on_set_current(self, msg: mavlink.MAVLink_message, now: float) -> None:
        try:
            self.vehicle.set_current(msg.seq + self.seq_offset)
        except Refused as refused:
            self.vehicle.say(mavlink.MAV_SEVERITY_WARNING, refused.reason)

    def _on_ack(self, msg: mavlink.MAVLink_message, now: float) -> None:
        """The end of a download, or the GCS cancelling its upload (as the spec allows)."""
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if self.upload is not None and self.upload.peer == peer:
            if msg.type == mavlink.MAV_MISSION_OPERATION_CANCELLED:
                log.info("mission upload cancelled by the GCS")
                self.upload = None
            return
        log.debug("GCS acknowledged a download: %d", msg.type)

    def _on_partial_write(self, msg: mavlink.MAVLink_message, now: float) -> None:
        self._ack(msg, mavlink.MAV_MISSION_UNSUPPORTED)  # whole-mission uploads only

    def _ack(self, msg: mavlink.MAVLink_message, result: int,
             mission_type: int | None = None) -> None:
        """MISSION_ACK to the sender, for the mission type its message was about."""
        if mission_type is None:
            mission_type = getattr(msg, "mission_type", MISSION)
        self.mav.mission_ack_send(msg.get_srcSystem(), msg.get_srcComponent(), result,
                                  mission_type)


def _kind(mission_type: int) -> str:
    return "fence" if mission_type == FENCE else "mission"
