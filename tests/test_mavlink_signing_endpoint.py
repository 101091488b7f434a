"""The vehicle endpoint with MAVLink 2 signing, against pymavlink clients using pymavlink's own
signing (its MAVLink signing state, as `mavfile.setup_signing` sets it) on in-memory links.
The aircraft is the kinematic STAND-IN: these tests are about the protocol, not flight."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.mavlink_support import Client, KinematicAircraft, of_type
from vehicle.mavlink import MavlinkEndpoint
from vehicle.mavlink.signing import LinkSigning, SigningMode, key_from_passphrase, ticks
from vehicle.model import Mode

M = mavlink2
VID = 7
UNIX_S = 1_767_225_600.0
KEY = key_from_passphrase("endpoint-test-passphrase")
OTHER_KEY = key_from_passphrase("not-the-key")


def _endpoint(mode: SigningMode) -> tuple[KinematicAircraft, MavlinkEndpoint]:
    aircraft = KinematicAircraft()
    aircraft.set_mode(Mode.GUIDED)
    return aircraft, MavlinkEndpoint(aircraft, VID, signing=LinkSigning(KEY, mode, UNIX_S))


def _client(endpoint: MavlinkEndpoint, link: str, key: bytes | None, system_id: int = 255) -> Client:
    """A pymavlink client; with a key it signs what it sends and verifies what it receives."""
    client = Client(endpoint, link, system_id)
    for mav in (client.mav, client.parser):
        if key is not None:
            mav.signing.secret_key = key
            mav.signing.timestamp = ticks(UNIX_S)
    client.mav.signing.sign_outgoing = key is not None
    return client


def _set_mode(client: Client, mode: Mode) -> M.MAVLink_message:
    return client.mav.command_long_encode(VID, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, int(mode), 0, 0, 0, 0, 0)


def _acks(messages: list[M.MAVLink_message]) -> list[int]:
    return [m.result for m in of_type(messages, "COMMAND_ACK")]


def test_required_unsigned_command_has_no_effect_and_is_counted() -> None:
    aircraft, endpoint = _endpoint(SigningMode.REQUIRED)
    plain = _client(endpoint, "plain", None)
    got = plain.exchange(_set_mode(plain, Mode.RTL), 0.1)
    assert aircraft.state().mode == Mode.GUIDED and not _acks(got)
    assert endpoint.signing is not None and endpoint.signing.stats.unsigned_rejected == 1
    assert endpoint.stats.frames_in == 0
    assert of_type(got, "HEARTBEAT"), "telemetry still reaches a console without the key (read only)"


def test_required_signed_command_is_accepted_and_the_ack_verifies() -> None:
    aircraft, endpoint = _endpoint(SigningMode.REQUIRED)
    signed = _client(endpoint, "signed", KEY)
    got = signed.exchange(_set_mode(signed, Mode.LOITER), 0.1)
    assert _acks(got) == [M.MAV_RESULT_ACCEPTED]
    assert aircraft.state().mode == Mode.LOITER
    assert all(m._signed for m in got), "every frame the vehicle sends is signed"
    assert endpoint.signing is not None and endpoint.signing.stats.signed == 1


def test_replayed_frames_are_rejected_on_the_same_and_on_another_link() -> None:
    aircraft, endpoint = _endpoint(SigningMode.REQUIRED)
    signed = _client(endpoint, "signed", KEY)
    loiter = bytes(_set_mode(signed, Mode.LOITER).pack(signed.mav))
    rtl = bytes(_set_mode(signed, Mode.RTL).pack(signed.mav))
    endpoint.receive("signed", loiter, 0.1)
    endpoint.receive("signed", rtl, 0.2)
    assert aircraft.state().mode == Mode.RTL
    endpoint.receive("signed", loiter, 0.3)  # captured and sent again
    endpoint.receive("attacker", loiter, 0.4)  # or on a new link of its own
    assert aircraft.state().mode == Mode.RTL
    assert endpoint.signing is not None and endpoint.signing.stats.replayed == 2


def test_wrong_key_is_rejected() -> None:
    aircraft, endpoint = _endpoint(SigningMode.REQUIRED)
    intruder = _client(endpoint, "intruder", OTHER_KEY)
    got = intruder.exchange(_set_mode(intruder, Mode.RTL), 0.1)
    assert aircraft.state().mode == Mode.GUIDED and not _acks(got)
    assert endpoint.signing is not None and endpoint.signing.stats.bad_signature == 1


@pytest.mark.parametrize("mode", list(SigningMode))
def test_setup_signing_over_the_link_is_ignored(mode: SigningMode) -> None:
    aircraft, endpoint = _endpoint(mode)
    signed = _client(endpoint, "signed", KEY)
    new_key = list(OTHER_KEY)
    signed.exchange(signed.mav.setup_signing_encode(VID, 1, new_key, ticks(UNIX_S)), 0.1)
    assert endpoint.stats.setup_signing_ignored == 1
    other = _client(endpoint, "other", OTHER_KEY, system_id=254)
    assert not _acks(other.exchange(_set_mode(other, Mode.RTL), 0.2))  # the new key did not take
    assert _acks(signed.exchange(_set_mode(signed, Mode.LOITER), 0.3)) == [M.MAV_RESULT_ACCEPTED]
    assert aircraft.state().mode == Mode.LOITER


def test_accept_unsigned_serves_both_but_still_drops_bad_signatures() -> None:
    aircraft, endpoint = _endpoint(SigningMode.ACCEPT_UNSIGNED)
    plain, signed = _client(endpoint, "plain", None), _client(endpoint, "signed", KEY, system_id=254)
    intruder = _client(endpoint, "intruder", OTHER_KEY, system_id=253)
    endpoint.receive("plain", bytes(_set_mode(plain, Mode.LOITER).pack(plain.mav)), 0.1)
    assert aircraft.state().mode == Mode.LOITER
    assert _acks(signed.exchange(_set_mode(signed, Mode.RTL), 0.2)) == [M.MAV_RESULT_ACCEPTED]
    assert aircraft.state().mode == Mode.RTL
    intruder.exchange(_set_mode(intruder, Mode.GUIDED), 0.3)
    assert aircraft.state().mode == Mode.RTL
    stats = endpoint.signing.stats if endpoint.signing else None
    assert stats is not None and (stats.unsigned_accepted, stats.signed, stats.bad_signature) == (1, 1, 1)


def test_unsigned_radio_status_is_exempt_when_required() -> None:
    _, endpoint = _endpoint(SigningMode.REQUIRED)
    radio = _client(endpoint, "radio", None, system_id=51)
    radio.exchange(radio.mav.radio_status_encode(200, 190, 100, 20, 10, 0, 0), 0.1)
    assert endpoint.stats.frames_in == 1
    assert endpoint.signing is not None and endpoint.signing.stats.unsigned_accepted == 1


def test_telemetry_is_signed_with_rising_timestamps_and_verifies_in_pymavlink() -> None:
    aircraft, endpoint = _endpoint(SigningMode.REQUIRED)
    signed = _client(endpoint, "signed", KEY)
    stamps: list[int] = []
    t = 0.0
    while t < 10.0:
        t = round(t + 0.1, 1)
        aircraft.step(t)
        assert endpoint.signing is not None
        endpoint.signing.advance(UNIX_S + t)
        out = endpoint.poll(t)
        stamps += [int.from_bytes(data[-12:-6], "little") for _, data in out]
        got = signed.pump(out)
        assert len(got) == len(out) and all(m._signed for m in got)
    assert len(stamps) > 200 and stamps == sorted(set(stamps))
    assert stamps[-1] >= ticks(UNIX_S + 10.0), "our timestamp follows the time we are given"
    assert {"HEARTBEAT", "GLOBAL_POSITION_INT", "BATTERY_STATUS"} <= {m.get_type() for m in signed.received}
