"""The MAVLink parameter protocol over a ParamStore: list, read and set, answered by PARAM_VALUE.

Parameters are floats on the wire. Integer parameters are reported as MAV_PARAM_TYPE_INT32 with
the value cast to float (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST, as ArduPilot does). A full
list is paced out over successive polls so a burst does not overrun a UDP receiver. A set that the
store refuses (unknown name, out of range) is answered with the unchanged value, which is the
protocol's way to say no, plus a STATUSTEXT with the reason.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Hashable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.mavlink.codec import Message, statustext
from vehicle.model import ParamSpec, ParamStore

M = mavlink2
LIST_BURST = 20  # PARAM_VALUEs per link per poll while streaming a full list
LinkId = Hashable


def _param_id(raw: bytes | str) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return raw.split("\x00", 1)[0]


class ParamProtocol:
    """PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET for one aircraft's store."""

    def __init__(self, store: ParamStore, mav: mavlink2.MAVLink) -> None:
        self._store = store
        self._mav = mav
        self._specs: list[ParamSpec] = list(store.specs())
        self._index = {spec.name: i for i, spec in enumerate(self._specs)}
        self._pending: dict[LinkId, deque[int]] = {}

    def message_ids(self) -> tuple[int, ...]:
        return (
            M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST,
            M.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
            M.MAVLINK_MSG_ID_PARAM_SET,
        )

    def handle(self, link: LinkId, msg: Message, now_s: float) -> list[Message]:
        msg_id = msg.get_msgId()
        if msg_id == M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST:
            self._pending[link] = deque(range(len(self._specs)))
            return []
        if msg_id == M.MAVLINK_MSG_ID_PARAM_REQUEST_READ:
            return self._read(msg)
        return self._set(msg)

    @property
    def busy(self) -> bool:
        """A full list is being streamed out."""
        return bool(self._pending)

    def poll(self, now_s: float) -> list[tuple[LinkId, Message]]:
        """The next slice of every full-list request in progress."""
        if not self._pending:
            return []
        out: list[tuple[LinkId, Message]] = []
        for link, queue in list(self._pending.items()):
            for _ in range(min(LIST_BURST, len(queue))):
                out.append((link, self.value_message(queue.popleft())))
            if not queue:
                del self._pending[link]
        return out

    def close_link(self, link: LinkId) -> None:
        self._pending.pop(link, None)

    def value_message(self, index: int) -> Message:
        spec = self._specs[index]
        ptype = M.MAV_PARAM_TYPE_INT32 if spec.integer else M.MAV_PARAM_TYPE_REAL32
        return self._mav.param_value_encode(
            spec.name.encode("ascii"), float(self._store.get(spec.name)), ptype, len(self._specs), index
        )

    def _read(self, msg: Message) -> list[Message]:
        index = msg.param_index
        if index < 0:
            index = self._index.get(_param_id(msg.param_id), -1)
        if not 0 <= index < len(self._specs):
            return [self._warn(f"no such parameter {_param_id(msg.param_id)}")]
        return [self.value_message(index)]

    def _set(self, msg: Message) -> list[Message]:
        name = _param_id(msg.param_id)
        index = self._index.get(name)
        if index is None:
            return [self._warn(f"no such parameter {name}")]
        value = float(msg.param_value)
        spec = self._specs[index]
        valid = math.isfinite(value) and (not spec.integer or value == int(value))
        if not valid or not self._store.set(name, value):
            refusal = self._warn(f"{name}: {value:g} refused (range {spec.min:g}..{spec.max:g})")
            return [self.value_message(index), refusal]
        return [self.value_message(index)]

    def _warn(self, text: str) -> Message:
        return statustext(self._mav, M.MAV_SEVERITY_WARNING, text)
