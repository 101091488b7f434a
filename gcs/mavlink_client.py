"""The ground station's MAVLink link to one vehicle: TCP, reconnecting with exponential backoff.

A thin shell: bytes from the socket go to `AircraftTelemetry.feed` (the pure state machine)
and, stamped, to the aircraft's rotating tlog. It sends a 1 Hz GCS HEARTBEAT (system 255,
component 190) so the vehicle sees a ground station, and asks once per connect for the streams
it uses (`STREAM_RATES_HZ`). With MAVLink signing (the telemetry's `signing`), what it sends
is signed and the signing clock is kept on the Unix time.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs.settings import AircraftEndpoint
from gcs.telemetry import GCS_COMPONENT_ID, GCS_SYSTEM_ID, AircraftTelemetry
from vehicle.control import RELEASE_COMMAND
from vehicle.mavlink.tlog import RotatingTlog

log = logging.getLogger(__name__)

HEARTBEAT_PERIOD_S = 1.0
# What the ground station asks each vehicle for, per ArduPilot stream group: the position the
# map shows at its refresh rate, attitude and speeds at half of it, the rest at 1-2 Hz so the
# tlog still holds every message type: 33 messages a second per aircraft, where every group
# at 10 Hz would be 111, two thirds of them unread by the state.
STREAM_RATES_HZ = {
    mavlink2.MAV_DATA_STREAM_POSITION: 10,
    mavlink2.MAV_DATA_STREAM_EXTRA1: 5,  # ATTITUDE
    mavlink2.MAV_DATA_STREAM_EXTRA2: 5,  # VFR_HUD
    mavlink2.MAV_DATA_STREAM_EXTENDED_STATUS: 2,  # SYS_STATUS, GPS_RAW_INT, mission, navigation
    mavlink2.MAV_DATA_STREAM_EXTRA3: 1,  # home, battery, system time, extended state
}
CONNECT_TIMEOUT_S = 2.0
READ_CHUNK_BYTES = 65536


def next_backoff_s(current_s: float, min_s: float, max_s: float) -> float:
    """Doubling backoff between reconnect attempts, clamped to [min_s, max_s]."""
    return min(max_s, max(min_s, current_s * 2))


class MavlinkLink:
    """Keeps one aircraft connected for as long as `run()` is awaited (cancel to stop)."""

    def __init__(
        self,
        endpoint: AircraftEndpoint,
        telemetry: AircraftTelemetry,
        tlog: RotatingTlog | None,
        reconnect_min_s: float,
        reconnect_max_s: float,
        on_messages: Callable[[int, int], None] | None = None,
    ) -> None:
        self.endpoint = endpoint
        self.telemetry = telemetry
        self.tlog = tlog
        self.reconnect_min_s = reconnect_min_s
        self.reconnect_max_s = reconnect_max_s
        self.on_messages = on_messages
        self._encoder = mavlink2.MAVLink(None, GCS_SYSTEM_ID, GCS_COMPONENT_ID)
        self._writer: asyncio.StreamWriter | None = None  # while connected

    async def run(self) -> None:
        backoff_s = self.reconnect_min_s
        while True:
            try:
                async with asyncio.timeout(CONNECT_TIMEOUT_S):
                    reader, writer = await asyncio.open_connection(
                        self.endpoint.host, self.endpoint.tcp_port()
                    )
            except (OSError, TimeoutError):
                await asyncio.sleep(backoff_s)
                backoff_s = next_backoff_s(backoff_s, self.reconnect_min_s, self.reconnect_max_s)
                continue
            backoff_s = self.reconnect_min_s
            self.telemetry.link_up()
            try:
                await self._session(reader, writer)
            except (OSError, ConnectionError) as exc:
                log.info("aircraft %d link lost: %s", self.endpoint.id, exc)
            finally:
                self.telemetry.link_down()
                writer.close()
                with contextlib.suppress(Exception):
                    await writer.wait_closed()
                if self.tlog is not None:
                    self.tlog.flush()
            await asyncio.sleep(self.reconnect_min_s)

    def send(self, message: mavlink2.MAVLink_message) -> bool:
        """Put one message on the link now; False when the aircraft is not connected."""
        writer = self._writer
        if writer is None or writer.is_closing():
            return False
        writer.write(self._pack(message))
        return True

    def release_message(self) -> mavlink2.MAVLink_message:
        """COMMAND_LONG handing the aircraft back to the swarm (vehicle.control.RELEASE_COMMAND)."""
        return self._encoder.command_long_encode(self.endpoint.id, 1, RELEASE_COMMAND, 0, 1, 0, 0, 0, 0, 0, 0)

    async def _session(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._writer = writer
        writer.write(self.stream_requests())
        heartbeat = asyncio.create_task(self._heartbeats(writer))
        try:
            while data := await reader.read(READ_CHUNK_BYTES):
                self._advance_signing()
                messages = self.telemetry.feed(data, time.monotonic(), time.time())
                if self.tlog is not None:
                    unix_s = time.time()
                    for message in messages:
                        self.tlog.write(bytes(message.get_msgbuf()), unix_s)
                if messages and self.on_messages is not None:
                    self.on_messages(self.endpoint.id, len(messages))
        finally:
            self._writer = None
            heartbeat.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await heartbeat

    async def _heartbeats(self, writer: asyncio.StreamWriter) -> None:
        while True:
            message = self._encoder.heartbeat_encode(
                mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, mavlink2.MAV_STATE_ACTIVE
            )
            writer.write(self._pack(message))
            await writer.drain()
            await asyncio.sleep(HEARTBEAT_PERIOD_S)

    def stream_requests(self) -> bytes:
        """REQUEST_DATA_STREAM of each group the ground station uses, at its rate (wire bytes)."""
        return b"".join(
            self._pack(self._encoder.request_data_stream_encode(self.endpoint.id, 1, group, rate_hz, 1))
            for group, rate_hz in STREAM_RATES_HZ.items()
        )

    def _pack(self, message: mavlink2.MAVLink_message) -> bytes:
        """Wire bytes of one message, signed when the link signs."""
        data = bytes(message.pack(self._encoder))
        signing = self.telemetry.signing
        if signing is None:
            return data
        self._advance_signing()
        return signing.signer.sign_frame(data)

    def _advance_signing(self) -> None:
        if self.telemetry.signing is not None:
            self.telemetry.signing.advance(time.time())
