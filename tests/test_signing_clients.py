"""The vehicle's clients with MAVLink signing: the companion's VehicleLink and the ground station's
AircraftTelemetry sign what they send (pymavlink's signing verifies it) and use only what
verifies of what their vehicle sends."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.vehicle_link import VehicleLink
from gcs.fleet import Fleet, aircraft_view
from vehicle.mavlink.codec import Encoder
from vehicle.mavlink.signing import LinkSigning, SigningMode, key_from_passphrase, ticks

M = mavlink2
UNIX_S = 1_767_225_600.0
KEY = key_from_passphrase("clients-passphrase")


def _vehicle(key: bytes | None) -> Encoder:
    signer = None if key is None else LinkSigning(key, SigningMode.REQUIRED, UNIX_S).signer
    return Encoder(4, 1, signer)


def _heartbeat(encoder: Encoder, custom_mode: int) -> bytes:
    return encoder.pack(encoder.mav.heartbeat_encode(M.MAV_TYPE_FIXED_WING, 3, 1, custom_mode, 4))


def _position(encoder: Encoder) -> bytes:
    return encoder.pack(
        encoder.mav.global_position_int_encode(1000, 470000000, 80000000, 300000, 300000, 0, 0, 0, 9000)
    )


def test_companion_link_signs_and_uses_only_verified_telemetry() -> None:
    link = VehicleLink(4, LinkSigning(KEY, SigningMode.REQUIRED, UNIX_S))
    out = link.poll(0.0)
    theirs = M.MAVLink(None, 4, 1)
    theirs.signing.secret_key, theirs.signing.timestamp = KEY, ticks(UNIX_S)
    sent = theirs.parse_buffer(out)
    assert sent and all(m._signed for m in sent) and sent[0].get_srcComponent() == 191
    link.receive(_heartbeat(_vehicle(None), 12), 0.1)  # unsigned: ignored
    link.receive(_heartbeat(_vehicle(key_from_passphrase("other")), 11), 0.2)  # wrong key: ignored
    assert link.state.mode == -1
    link.receive(_heartbeat(_vehicle(KEY), 15), 0.3)
    assert link.state.mode == 15
    assert link.signing is not None
    assert (link.signing.stats.unsigned_rejected, link.signing.stats.bad_signature) == (1, 1)


def test_ground_station_telemetry_drops_what_does_not_verify() -> None:
    fleet = Fleet([4], None, 3.0, mavlink_key=KEY)
    telemetry = fleet.aircraft[4]
    assert telemetry.signing is not None
    telemetry.signing.advance(UNIX_S)
    telemetry.feed(_position(_vehicle(None)) + _heartbeat(_vehicle(None), 12), 0.0, UNIX_S)
    assert telemetry.state.lat is None and telemetry.state.mode_number is None
    signed = _vehicle(KEY)
    telemetry.feed(_position(signed) + _heartbeat(signed, 12), 0.1, UNIX_S)
    assert telemetry.state.lat == 47.0 and telemetry.state.mode_number == 12
    assert aircraft_view(telemetry, None, 0.1, 3.0)["link"]["signing_rejected"] == 2
    unsigned_fleet = Fleet([4], None, 3.0)
    unsigned_fleet.aircraft[4].feed(_position(_vehicle(None)), 0.0, UNIX_S)
    assert unsigned_fleet.aircraft[4].state.lat == 47.0  # without a key: as before
