"""The MAVLink mission protocol (upload, download, clear, set current) as a per-link state machine.

Follows the MAVLink mission microservice: an upload is MISSION_COUNT, then the vehicle requests
each item with MISSION_REQUEST_INT (retrying after `RETRY_S`, giving up after `MAX_RETRIES`) and
ends with MISSION_ACK; a download is MISSION_REQUEST_LIST -> MISSION_COUNT, then the client
requests items (MISSION_REQUEST_INT gets MISSION_ITEM_INT, the old MISSION_REQUEST gets
MISSION_ITEM) and acknowledges. `mission_type` is echoed. MAV_MISSION_TYPE_MISSION is the
aircraft's mission: seq 0 is home, ArduPilot style, and downloads report the current home there.
MAV_MISSION_TYPE_FENCE is the geofence (`vehicle.fence`: inclusion polygon vertices and circles,
no home item); rally reports empty and refuses uploads. One upload of each type at a time
across all links (as ArduPilot, whose mission, fence and rally transfers are independent), so
a companion can send the fence while a mission goes up; downloads run per link.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.fence import FENCE_COMMANDS, Fence
from vehicle.mavlink.codec import Message, statustext
from vehicle.model import AircraftControl, MissionItem

M = mavlink2
RETRY_S = 1.0
MAX_RETRIES = 5
DOWNLOAD_IDLE_S = 10.0
MAX_ITEMS = 700
SUPPORTED_COMMANDS = frozenset(
    {
        M.MAV_CMD_NAV_WAYPOINT,
        M.MAV_CMD_NAV_LOITER_UNLIM,
        M.MAV_CMD_NAV_LOITER_TURNS,
        M.MAV_CMD_NAV_LOITER_TIME,
        M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        M.MAV_CMD_NAV_TAKEOFF,
        M.MAV_CMD_DO_JUMP,
        M.MAV_CMD_DO_CHANGE_SPEED,
    }
)
_GLOBAL_FRAMES = {  # as received -> as stored (the _INT variants only said "x/y are 1e7 integers")
    M.MAV_FRAME_GLOBAL: M.MAV_FRAME_GLOBAL,
    M.MAV_FRAME_GLOBAL_INT: M.MAV_FRAME_GLOBAL,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
}
_OTHER_FRAMES = frozenset({M.MAV_FRAME_MISSION})
LinkId = Hashable


@dataclass(slots=True)
class _Upload:
    link: LinkId
    peer: tuple[int, int]
    count: int
    mission_type: int
    items: list[MissionItem] = field(default_factory=list)
    last_request_s: float = 0.0
    retries: int = 0


@dataclass(slots=True)
class _Download:
    peer: tuple[int, int]
    items: list[MissionItem]
    mission_type: int
    last_activity_s: float


STORED_TYPES = frozenset({M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE})


def item_from_message(msg: Message, is_int: bool) -> tuple[MissionItem | None, int]:
    """A received MISSION_ITEM(_INT) as a MissionItem, or (None, MAV_MISSION_* error)."""
    fence = msg.mission_type == M.MAV_MISSION_TYPE_FENCE
    frame = msg.frame
    if frame in _GLOBAL_FRAMES:
        scale = 1e-7 if is_int else 1.0
        lat, lon = msg.x * scale, msg.y * scale
        if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
            return None, M.MAV_MISSION_INVALID_PARAM5_X
        if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
            return None, M.MAV_MISSION_INVALID_PARAM6_Y
        frame = _GLOBAL_FRAMES[frame]
    elif frame in _OTHER_FRAMES:
        lat, lon = float(msg.x), float(msg.y)
    else:
        return None, M.MAV_MISSION_UNSUPPORTED_FRAME
    if fence and (msg.command not in FENCE_COMMANDS or frame not in _GLOBAL_FRAMES.values()):
        return None, M.MAV_MISSION_UNSUPPORTED
    if not fence and msg.seq != 0 and msg.command not in SUPPORTED_COMMANDS:
        return None, M.MAV_MISSION_UNSUPPORTED
    if not math.isfinite(msg.z):
        return None, M.MAV_MISSION_INVALID_PARAM7
    params = (msg.param1, msg.param2, msg.param3, msg.param4)
    for index, value in enumerate(params):
        if math.isinf(value):  # NaN is allowed: MAVLink uses it for "unchanged / default"
            return None, M.MAV_MISSION_INVALID_PARAM1 + index
    item = MissionItem(
        seq=msg.seq,
        command=msg.command,
        frame=frame,
        param1=msg.param1,
        param2=msg.param2,
        param3=msg.param3,
        param4=msg.param4,
        lat_deg=lat,
        lon_deg=lon,
        alt_m=msg.z,
        autocontinue=bool(msg.autocontinue),
    )
    return item, M.MAV_MISSION_ACCEPTED


class MissionProtocol:
    """Mission transfers for one aircraft; `handle` answers a message, `poll` drives retries."""

    def __init__(
        self,
        aircraft: AircraftControl,
        mav: mavlink2.MAVLink,
        mission_current: Callable[[], Message],
        fence: Fence | None = None,
    ) -> None:
        self._aircraft = aircraft
        self.fence = fence if fence is not None else Fence()
        self.fence_refusal = ""  # why the last fence upload was refused
        self._mav = mav
        self._mission_current = mission_current
        self._uploads: dict[int, _Upload] = {}  # mission type -> its upload in progress
        self.stored_by: list[tuple[int, int]] = []  # sender of each accepted mission; the endpoint drains it
        self._downloads: dict[LinkId, _Download] = {}
        self._handlers: dict[int, Callable[[LinkId, Message, float], list[Message]]] = {
            M.MAVLINK_MSG_ID_MISSION_COUNT: self._on_count,
            M.MAVLINK_MSG_ID_MISSION_ITEM_INT: self._on_item,
            M.MAVLINK_MSG_ID_MISSION_ITEM: self._on_item,
            M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: self._on_request_list,
            M.MAVLINK_MSG_ID_MISSION_REQUEST_INT: self._on_request,
            M.MAVLINK_MSG_ID_MISSION_REQUEST: self._on_request,
            M.MAVLINK_MSG_ID_MISSION_ACK: self._on_ack,
            M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: self._on_clear,
            M.MAVLINK_MSG_ID_MISSION_SET_CURRENT: self._on_set_current,
        }

    def message_ids(self) -> tuple[int, ...]:
        return tuple(self._handlers)

    @property
    def busy(self) -> bool:
        """A transfer is in progress (so `poll` has retries or expiries to look at)."""
        return bool(self._uploads) or bool(self._downloads)

    def handle(self, link: LinkId, msg: Message, now_s: float) -> list[Message]:
        return self._handlers[msg.get_msgId()](link, msg, now_s)

    def poll(self, now_s: float) -> list[tuple[LinkId, Message]]:
        """Re-request an overdue upload item, cancel a dead upload, forget idle downloads."""
        out: list[tuple[LinkId, Message]] = []
        for mtype, up in list(self._uploads.items()):
            if now_s - up.last_request_s < RETRY_S:
                continue
            if up.retries >= MAX_RETRIES:
                del self._uploads[mtype]
                out.append((up.link, self._ack(up.peer, M.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)))
            else:
                up.retries += 1
                out.append((up.link, self._request(up, now_s)))
        for link in [k for k, d in self._downloads.items() if now_s - d.last_activity_s > DOWNLOAD_IDLE_S]:
            del self._downloads[link]
        return out

    def abort_upload(self, peer: tuple[int, int]) -> None:
        """Forget an upload in progress from `peer` (its sender lost the right to change the mission)."""
        self._uploads = {t: up for t, up in self._uploads.items() if up.peer != peer}

    def close_link(self, link: LinkId) -> None:
        self._downloads.pop(link, None)
        self._uploads = {t: up for t, up in self._uploads.items() if up.link != link}

    # upload -----------------------------------------------------------------------------------
    def _on_count(self, link: LinkId, msg: Message, now_s: float) -> list[Message]:
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = msg.mission_type
        current = self._uploads.get(mtype)
        if current is not None and current.link != link:
            return [self._ack(peer, M.MAV_MISSION_DENIED, mtype)]  # another link is uploading
        self._uploads.pop(mtype, None)
        if mtype not in STORED_TYPES:
            return [self._ack(peer, M.MAV_MISSION_UNSUPPORTED, mtype)]
        if msg.count > MAX_ITEMS:
            return [self._ack(peer, M.MAV_MISSION_NO_SPACE, mtype)]
        if msg.count == 0:
            return [self._ack(peer, self._store([], peer, mtype), mtype)]
        up = self._uploads[mtype] = _Upload(link, peer, msg.count, mtype)
        return [self._request(up, now_s)]

    def _on_item(self, link: LinkId, msg: Message, now_s: float) -> list[Message]:
        up = self._uploads.get(msg.mission_type)
        if up is None or up.link != link:
            if any(u.link == link for u in self._uploads.values()):  # an item of another type
                peer = (msg.get_srcSystem(), msg.get_srcComponent())
                return [self._ack(peer, M.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type)]
            return []  # not uploading on this link: stray or duplicate item
        expected = len(up.items)
        if msg.seq != expected:
            return [self._request(up, now_s)] if msg.seq > expected else []  # ask again / ignore repeat
        item, error = item_from_message(msg, msg.get_msgId() == M.MAVLINK_MSG_ID_MISSION_ITEM_INT)
        if item is None:
            del self._uploads[up.mission_type]
            return [self._ack(up.peer, error, up.mission_type)]
        up.items.append(item)
        up.retries = 0
        if len(up.items) < up.count:
            return [self._request(up, now_s)]
        del self._uploads[up.mission_type]
        out = [self._ack(up.peer, self._store(up.items, up.peer, up.mission_type), up.mission_type)]
        if up.mission_type == M.MAV_MISSION_TYPE_FENCE and self.fence_refusal:
            out.append(statustext(self._mav, M.MAV_SEVERITY_WARNING, self.fence_refusal))
        return out

    def _store(self, items: list[MissionItem], peer: tuple[int, int], mtype: int) -> int:
        if mtype == M.MAV_MISSION_TYPE_FENCE:
            self.fence_refusal = self.fence.set(items)
            return M.MAV_MISSION_ERROR if self.fence_refusal else M.MAV_MISSION_ACCEPTED
        result = self._aircraft.set_mission(items)
        if not result.accepted:
            return M.MAV_MISSION_ERROR
        self.stored_by.append(peer)
        return M.MAV_MISSION_ACCEPTED

    def _request(self, up: _Upload, now_s: float) -> Message:
        up.last_request_s = now_s
        return self._mav.mission_request_int_encode(up.peer[0], up.peer[1], len(up.items), up.mission_type)

    # download ---------------------------------------------------------------------------------
    def _on_request_list(self, link: LinkId, msg: Message, now_s: float) -> list[Message]:
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = msg.mission_type
        if mtype == M.MAV_MISSION_TYPE_MISSION:
            items = self._download_items()
        else:
            items = list(self.fence.items) if mtype == M.MAV_MISSION_TYPE_FENCE else []
        if items:
            self._downloads[link] = _Download(peer, items, mtype, now_s)
        return [self._mav.mission_count_encode(peer[0], peer[1], len(items), mtype)]

    def _download_items(self) -> list[MissionItem]:
        """The stored mission with the current home as seq 0 (MSL altitude, as ArduPilot reports)."""
        home = self._aircraft.home
        home_item = MissionItem(
            0,
            M.MAV_CMD_NAV_WAYPOINT,
            M.MAV_FRAME_GLOBAL,
            lat_deg=home.lat_deg,
            lon_deg=home.lon_deg,
            alt_m=home.alt_msl_m,
        )
        return [home_item, *self._aircraft.mission()[1:]]

    def _on_request(self, link: LinkId, msg: Message, now_s: float) -> list[Message]:
        down = self._downloads.get(link)
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if down is None or msg.mission_type != down.mission_type:
            return [self._ack(peer, M.MAV_MISSION_ERROR, msg.mission_type)]
        if not 0 <= msg.seq < len(down.items):
            return [self._ack(peer, M.MAV_MISSION_INVALID_SEQUENCE, msg.mission_type)]
        down.last_activity_s = now_s
        as_int = msg.get_msgId() == M.MAVLINK_MSG_ID_MISSION_REQUEST_INT
        return [self._item_message(peer, down.items[msg.seq], as_int, down.mission_type)]

    def _item_message(self, peer: tuple[int, int], item: MissionItem, as_int: bool, mtype: int) -> Message:
        mission = mtype == M.MAV_MISSION_TYPE_MISSION
        current = 1 if mission and item.seq == self._aircraft.mission_current else 0
        x: float
        y: float
        if item.frame in _GLOBAL_FRAMES and as_int:
            x, y = round(item.lat_deg * 1e7), round(item.lon_deg * 1e7)
        elif as_int:
            x, y = int(item.lat_deg), int(item.lon_deg)
        else:
            x, y = item.lat_deg, item.lon_deg
        encode = self._mav.mission_item_int_encode if as_int else self._mav.mission_item_encode
        return encode(
            peer[0],
            peer[1],
            item.seq,
            item.frame,
            item.command,
            current,
            int(item.autocontinue),
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            x,
            y,
            item.alt_m,
            mtype,
        )

    def _on_ack(self, link: LinkId, msg: Message, now_s: float) -> list[Message]:
        self._downloads.pop(link, None)
        up = self._uploads.get(msg.mission_type)
        if up is not None and up.link == link:
            del self._uploads[msg.mission_type]  # the client gave up on its upload
        return []

    # clear / set current ----------------------------------------------------------------------
    def _on_clear(self, link: LinkId, msg: Message, now_s: float) -> list[Message]:
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        mtype = msg.mission_type
        if mtype not in (*STORED_TYPES, M.MAV_MISSION_TYPE_ALL):
            return [self._ack(peer, M.MAV_MISSION_ACCEPTED, mtype)]  # nothing stored of that type
        if mtype in self._uploads or (mtype == M.MAV_MISSION_TYPE_ALL and self._uploads):
            return [self._ack(peer, M.MAV_MISSION_DENIED, mtype)]
        if mtype in (M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_ALL):
            self.fence.set([])
        if mtype == M.MAV_MISSION_TYPE_FENCE:
            return [self._ack(peer, M.MAV_MISSION_ACCEPTED, mtype)]
        return [self._ack(peer, self._store([], peer, M.MAV_MISSION_TYPE_MISSION), mtype)]

    def _on_set_current(self, link: LinkId, msg: Message, now_s: float) -> list[Message]:
        result = self._aircraft.set_mission_current(msg.seq)
        if not result.accepted:
            return [statustext(self._mav, M.MAV_SEVERITY_WARNING, result.reason or "bad mission seq")]
        return [self._mission_current()]

    def _ack(self, peer: tuple[int, int], result: int, mtype: int) -> Message:
        return self._mav.mission_ack_encode(peer[0], peer[1], result, mtype)
