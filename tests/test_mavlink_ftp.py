"""The read-only MAVLink FTP server: the parameter file flow MAVProxy and QGroundControl use, the
refusals, the spec's retry rule, sessions, paced bursts and hostile payloads.

Requests are real FILE_TRANSFER_PROTOCOL frames from a pymavlink encoder, decoded by pymavlink
before they reach the server; the FTP header is packed and unpacked here with `struct`, not with
the server's own codec, and the parameter file is decoded with MAVProxy's own parser.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from MAVProxy.modules.lib.param_ftp import ftp_param_decode
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.mavlink_support import STANDIN_PARAMS, DictParams
from vehicle.mavlink import ftp
from vehicle.mavlink.ftp import FtpServer
from vehicle.mavlink.params import ParamProtocol
from vehicle.model import ParamSpec

M = mavlink2
VID = 7
HEADER = struct.Struct("<HBBBBBxI")
PARAM_FILE = b"@PARAM/param.pck"
OPEN, READ, BURST, TERMINATE, RESET = 4, 5, 15, 1, 2
ACK, NAK = 128, 129
ERR_FAIL_ERRNO, ERR_SIZE, ERR_SESSION, ERR_NO_SESSIONS, ERR_EOF, ERR_UNKNOWN, ERR_NOT_FOUND = (
    2,
    3,
    4,
    5,
    6,
    7,
    10,
)


@dataclass(frozen=True)
class Reply:
    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes
    target: tuple[int, int]

    @property
    def error(self) -> int:
        assert self.opcode == NAK, self
        return self.data[0]


class Peer:
    """A client (system, component) whose requests go over the wire format into the server."""

    def __init__(
        self, server: FtpServer, link: object = "a", system: int = 255, component: int = 190
    ) -> None:
        self.server, self.link = server, link
        self.mav = M.MAVLink(None, system, component)
        self.decoder = M.MAVLink(None, 1, 1)
        self.ids = (system, component)

    def send(
        self,
        seq: int,
        opcode: int,
        data: bytes = b"",
        *,
        session: int = 0,
        size: int | None = None,
        offset: int = 0,
        now: float = 0.0,
        target: tuple[int, int] = (VID, 1),
    ) -> list[Reply]:
        header = HEADER.pack(seq, session, opcode, len(data) if size is None else size, 0, 0, offset)
        return self.send_raw(header + data, now=now, target=target)

    def send_raw(
        self, payload: bytes, *, now: float = 0.0, target: tuple[int, int] = (VID, 1)
    ) -> list[Reply]:
        padded = list(payload.ljust(251, b"\x00"))
        wire = self.mav.file_transfer_protocol_encode(0, *target, padded).pack(self.mav)
        (msg,) = self.decoder.parse_buffer(bytes(wire))
        return self.parse(self.server.handle(self.link, msg, now))

    def poll(self, now: float) -> list[Reply]:
        return self.parse([m for link, m in self.server.poll(now) if link == self.link])

    def parse(self, messages: Sequence[M.MAVLink_message]) -> list[Reply]:
        out = []
        for msg in messages:
            raw = bytes(msg.pack(self.decoder))
            (back,) = M.MAVLink(None, 2, 2).parse_buffer(raw)  # as the client sees it on the wire
            payload = bytes(back.payload)
            fields = HEADER.unpack_from(payload)
            out.append(
                Reply(*fields, payload[12 : 12 + fields[3]], (back.target_system, back.target_component))
            )
        return out

    def download(self, path: bytes = PARAM_FILE, session: int = 0, block: int = 239) -> bytes:
        """OpenFileRO, then bursts until the end, as MAVProxy does it (checking every packet)."""
        (opened,) = self.send(1, OPEN, path, session=session)
        assert (opened.opcode, opened.size) == (ACK, 4), opened
        expected = struct.unpack("<I", opened.data)[0]
        data, seq, now = b"", 2, 0.0
        while True:
            replies = self.send(seq, BURST, session=session, size=block, offset=len(data), now=now)
            assert replies == []  # burst packets come from poll
            while True:
                now += ftp.BURST_INTERVAL_S
                packets = self.poll(now)
                assert packets
                for p in packets:
                    assert (p.seq, p.session, p.req_opcode, p.target) == (seq + 1, session, BURST, self.ids)
                    seq = p.seq
                    if p.opcode == NAK:
                        assert p.error == ERR_EOF and len(data) == expected
                        return data
                    assert p.offset == len(data) and p.size <= block
                    data += p.data
                    if p.burst_complete:
                        if p.size < block:
                            assert len(data) == expected
                            return data
                        break
                else:
                    continue
                break


def server_for(specs: Sequence[ParamSpec] = STANDIN_PARAMS) -> tuple[FtpServer, DictParams]:
    store = DictParams(specs)
    return FtpServer(store, M.MAVLink(None, VID, 1)), store


def param_request_list(store: DictParams) -> dict[str, tuple[float, int]]:
    """What PARAM_REQUEST_LIST gives for the same store, as received: name -> (value, MAV_PARAM_TYPE)."""
    mav, client = M.MAVLink(None, VID, 1), M.MAVLink(None, 255, 190)
    protocol = ParamProtocol(store, mav)
    protocol.handle("a", M.MAVLink_param_request_list_message(VID, 1), 0.0)
    got: dict[str, tuple[float, int]] = {}
    while protocol.busy:
        for _, msg in protocol.poll(0.0):
            (received,) = client.parse_buffer(bytes(msg.pack(mav)))
            got[received.param_id] = (received.param_value, received.param_type)
    return got


MAV_TYPE_OF_PCK = {3: M.MAV_PARAM_TYPE_INT32, 4: M.MAV_PARAM_TYPE_REAL32}


@pytest.mark.parametrize("query", [b"", b"?withdefaults=1"])
def test_param_file_holds_exactly_what_param_request_list_gives(query: bytes) -> None:
    server, store = server_for()
    assert store.set("WP_RADIUS_M", 75.5) and store.set("GUID_PERIOD_MS", 250)
    data = Peer(server).download(PARAM_FILE + query)
    decoded = ftp_param_decode(data)
    assert decoded is not None
    listed = param_request_list(store)
    assert [n.decode() for n, _, _ in decoded.params] == list(listed)  # same names, same order
    assert {n.decode(): (v, MAV_TYPE_OF_PCK[t]) for n, v, t in decoded.params} == listed  # both float32
    assert struct.unpack_from("<H", data)[0] == (0x671C if query else 0x671B)
    if query:
        defaults = {n.decode(): v for n, v, _ in decoded.defaults}
        assert defaults == {s.name: pytest.approx(s.default) for s in STANDIN_PARAMS}
    else:
        assert decoded.defaults is None


def test_real_parameter_specs_and_shared_prefixes() -> None:
    """The vehicle's own parameters (many shared prefixes: TECS_, AIRSPEED_, PTCH_LIM_) round-trip."""
    from vehicle.params import PARAM_SPECS

    server, store = server_for(PARAM_SPECS)
    decoded = ftp_param_decode(Peer(server).download(PARAM_FILE + b"?withdefaults=1"))
    assert decoded is not None
    assert {n.decode(): v for n, v, _ in decoded.params} == {
        k: v for k, (v, _) in param_request_list(store).items()
    }


def test_burst_is_paced_over_polls_and_counts_seq_on() -> None:
    specs = [ParamSpec(f"P{i:04d}_{'X' * (i % 9)}", float(i), 0.0, 1e6) for i in range(400)]
    server, _ = server_for(specs)
    peer = Peer(server)
    (opened,) = peer.send(10, OPEN, PARAM_FILE)
    size = struct.unpack("<I", opened.data)[0]
    assert size > 20 * 239
    assert peer.send(11, BURST, size=239) == []
    first = peer.poll(100.0)
    assert len(first) == ftp.BURST_CHUNK and peer.poll(100.0) == []  # not again in the same instant
    assert peer.poll(100.0 + ftp.BURST_INTERVAL_S / 2) == []
    packets = first
    now = 100.0
    while not packets[-1].burst_complete:
        now += ftp.BURST_INTERVAL_S
        packets += peer.poll(now)
    assert [p.seq for p in packets] == list(range(12, 12 + len(packets)))
    assert [p.offset for p in packets] == [i * 239 for i in range(len(packets))]
    assert sum(p.size for p in packets) == size and packets[-1].size < 239
    assert not server.busy and peer.poll(now + 1.0) == []
    decoded = ftp_param_decode(b"".join(p.data for p in packets))
    assert decoded is not None and len(decoded.params) == 400


def test_burst_ending_on_a_block_boundary_ends_with_an_eof_nak_and_small_blocks_are_honoured() -> None:
    server, _ = server_for()
    peer = Peer(server)
    (opened,) = peer.send(1, OPEN, PARAM_FILE)
    size = struct.unpack("<I", opened.data)[0]
    blocks = range(239, ftp.MIN_BURST_BLOCK - 1, -1)
    block = next(b for b in blocks if size % b == 0 and size // b <= ftp.BURST_CHUNK - 1)
    peer.send(2, BURST, size=block)
    packets = peer.poll(1.0)
    assert [p.opcode for p in packets] == [ACK] * (size // block) + [NAK]
    assert all(p.size == block and not p.burst_complete for p in packets[:-1])
    assert (
        packets[-1].error == ERR_EOF and packets[-1].offset == size and packets[-1].seq == 3 + size // block
    )
    assert peer.download(block=block) == b"".join(p.data for p in packets[:-1])


def test_read_file_gap_fills_and_refusals() -> None:
    server, _ = server_for()
    peer = Peer(server)
    whole = peer.download(session=4)
    (part,) = peer.send(20, READ, session=4, size=10, offset=5)
    assert (part.opcode, part.seq, part.offset, part.data) == (ACK, 21, 5, whole[5:15])
    (tail,) = peer.send(21, READ, session=4, size=239, offset=len(whole) - 3)
    assert tail.data == whole[-3:]
    assert peer.send(22, READ, session=4, size=10, offset=len(whole))[0].error == ERR_EOF
    assert peer.send(23, READ, session=4, size=10, offset=10**9)[0].error == ERR_EOF
    assert peer.send(24, BURST, session=4, size=10, offset=len(whole) + 1)[0].error == ERR_EOF
    assert peer.send(25, READ, session=4, size=0)[0].error == ERR_SIZE
    assert peer.send(26, READ, session=4, size=240)[0].error == ERR_SIZE
    assert peer.send(27, READ, session=9, size=10)[0].error == ERR_SESSION  # never opened
    assert peer.send(28, BURST, session=9)[0].error == ERR_SESSION


@pytest.mark.parametrize(
    ("opcode", "data", "error"),
    [
        (OPEN, b"@PARAM/param.pck?withdefaults=2", ERR_FAIL_ERRNO),
        (OPEN, b"@PARAM/param.pck?start=4", ERR_FAIL_ERRNO),  # past the last of the 4 parameters
        (OPEN, b"@PARAM/param.pck?count=x", ERR_FAIL_ERRNO),
        (OPEN, b"@PARAM/other.pck", ERR_NOT_FOUND),
        (OPEN, b"/APM/LOGS/1.BIN", ERR_NOT_FOUND),
        (OPEN, b"@PARAM/param.pck\xff", ERR_NOT_FOUND),
        (OPEN, b"", ERR_SIZE),
        (3, b"/APM", ERR_NOT_FOUND),  # ListDirectory of what we do not have
        (14, b"@SYS/threads.txt", ERR_NOT_FOUND),  # CalcFileCRC32
        *[(op, PARAM_FILE, ERR_UNKNOWN) for op in (6, 7, 8, 9, 10, 11, 12, 13)],  # writes, rename
        (16, b"/", ERR_UNKNOWN),  # ListDirectoryWithTime, newer than this server
        (99, b"", ERR_UNKNOWN),
    ],
)
def test_everything_else_is_refused_at_once_with_the_right_error(
    opcode: int, data: bytes, error: int
) -> None:
    server, _ = server_for()
    (nak,) = Peer(server, system=250, component=191).send(41, opcode, data, session=6)
    assert (nak.opcode, nak.seq, nak.session, nak.req_opcode, nak.target) == (NAK, 42, 6, opcode, (250, 191))
    assert nak.error == error and nak.size == (2 if error == ERR_FAIL_ERRNO else 1)
    if error == ERR_FAIL_ERRNO:
        assert nak.data[1] == 22  # EINVAL, as ArduPilot answers a query it cannot serve


def test_a_subset_query_serves_that_slice_with_the_total_in_the_header() -> None:
    server, _ = server_for()
    data = Peer(server).download(PARAM_FILE + b"?start=1&count=2&unknown=5")
    assert struct.unpack_from("<HHH", data) == (0x671B, 2, 4)
    assert data[6:8] == bytes([4, (len("TURN_RADIUS_M") - 1) << 4])  # first entry: no prefix to share


def test_repeated_requests_get_the_same_reply() -> None:
    server, store = server_for()
    peer = Peer(server)
    first = peer.send(5, OPEN, PARAM_FILE, session=2)
    assert store.set("AIRSPEED_CRUISE", 33.25)  # a retry must not take a new snapshot
    assert peer.send(5, OPEN, PARAM_FILE, session=2) == first
    assert server.stats.repeats == 1
    again = peer.send(6, OPEN, PARAM_FILE, session=2)  # a new request: the new value
    assert again[0].seq == 7
    data = peer.download(session=2)
    decoded = ftp_param_decode(data)
    assert decoded is not None and dict((n, v) for n, v, _ in decoded.params)[b"AIRSPEED_CRUISE"] == 33.25
    ack = peer.send(50, TERMINATE, session=2)
    assert peer.send(50, TERMINATE, session=2) == ack and ack[0].opcode == ACK
    assert peer.send(51, READ, session=2, size=10)[0].error == ERR_SESSION  # closed
    peer.send(60, OPEN, PARAM_FILE, session=3)
    peer.send(61, BURST, session=3)
    once = peer.poll(1.0)
    peer.send(61, BURST, session=3)  # a repeated burst is sent again from the snapshot
    assert peer.poll(1.0) == once


def test_sessions_are_per_client_reset_and_bounded() -> None:
    server, _ = server_for()
    mavproxy, qgc = Peer(server, system=255, component=230), Peer(server, system=255, component=190)
    other_link = Peer(server, link="b", system=255, component=230)
    for peer in (mavproxy, qgc, other_link):
        assert peer.send(1, OPEN, PARAM_FILE, session=0)[0].opcode == ACK
    assert mavproxy.send(2, RESET)[0].opcode == ACK
    assert mavproxy.send(3, READ, size=10)[0].error == ERR_SESSION
    assert qgc.send(3, READ, size=10)[0].opcode == ACK  # another client's session is untouched
    assert other_link.send(3, READ, size=10)[0].opcode == ACK  # and so is the same client elsewhere
    assert qgc.send(4, TERMINATE, session=77)[0].opcode == ACK  # nothing open there: closed all the same
    server.close_link("b")
    assert other_link.send(5, READ, size=10)[0].error == ERR_SESSION
    server, _ = server_for()
    count = ftp.MAX_SESSIONS // ftp.MAX_CLIENT_SESSIONS
    clients = [Peer(server, link="c", component=c) for c in range(count)]
    opened = [
        peer.send(1, OPEN, PARAM_FILE, session=s, now=1.0)[0]
        for peer in clients
        for s in range(ftp.MAX_CLIENT_SESSIONS)
    ]
    assert [r.opcode for r in opened].count(ACK) == ftp.MAX_SESSIONS
    busy = Peer(server, link="d")
    assert busy.send(1, OPEN, PARAM_FILE, session=0, now=1.0)[0].error == ERR_NO_SESSIONS
    late = busy.send(1, OPEN, PARAM_FILE, session=200, now=1.0 + ftp.SESSION_BUSY_S)
    assert late[0].opcode == ACK  # an idle session makes room


def test_one_client_opening_every_session_locks_nobody_else_out() -> None:
    server, _ = server_for()
    greedy, other = Peer(server, link="g", component=1), Peer(server, link="g", component=2)
    opened = [greedy.send(1, OPEN, PARAM_FILE, session=s, now=1.0)[0] for s in range(2 * ftp.MAX_SESSIONS)]
    assert all(r.opcode == ACK for r in opened)  # each replaces the client's own oldest
    assert other.send(1, OPEN, PARAM_FILE, session=0, now=1.0)[0].opcode == ACK
    assert greedy.send(2, READ, session=0, size=10, now=1.0)[0].error == ERR_SESSION  # its oldest went
    newest = 2 * ftp.MAX_SESSIONS - 1
    assert greedy.send(2, READ, session=newest, size=10, now=1.0)[0].opcode == ACK


def test_a_burst_of_size_one_sends_no_more_packets_than_min_block_allows() -> None:
    server, _ = server_for()
    peer = Peer(server)
    (opened,) = peer.send(1, OPEN, PARAM_FILE)
    size = struct.unpack("<I", opened.data)[0]
    peer.send(2, BURST, size=1)
    packets, now = [], 0.0
    while server.busy:
        now += ftp.BURST_INTERVAL_S
        packets += peer.poll(now)
    assert len(packets) <= size // ftp.MIN_BURST_BLOCK + 2  # before: one packet per byte
    assert b"".join(p.data for p in packets) == peer.download()


def test_list_directory_and_crc() -> None:
    server, _ = server_for()
    peer = Peer(server)
    (root,) = peer.send(1, 3, b"/")
    assert (root.opcode, root.data) == (ACK, b"D@PARAM\x00")
    size = len(peer.download())
    (listing,) = peer.send(9, 3, b"@PARAM/")
    assert listing.data == f"Fparam.pck\t{size}\x00".encode()
    assert peer.send(10, 3, b"@PARAM", offset=1)[0].error == ERR_EOF
    (crc,) = peer.send(11, 14, PARAM_FILE)
    assert (crc.opcode, crc.size) == (ACK, 4)
    assert struct.unpack("<I", crc.data)[0] == reference_crc32(peer.download())


def reference_crc32(data: bytes) -> int:
    """ArduPilot's crc_crc32, bit by bit: reflected polynomial 0xEDB88320, zero seed, no final xor."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ (0xEDB88320 if crc & 1 else 0)
    return crc


def test_acks_and_naks_sent_to_us_are_ignored() -> None:
    server, _ = server_for()
    peer = Peer(server)
    assert peer.send(1, ACK, b"x") == [] and peer.send(2, NAK, b"\x01") == []
    assert server.stats.ignored == 2 and server.stats.requests == 0


@settings(max_examples=300, deadline=None)
@given(
    payload=st.binary(min_size=0, max_size=251),
    opened=st.booleans(),
)
def test_garbage_payloads_are_answered_never_raised(payload: bytes, opened: bool) -> None:
    """Any 251 bytes (header fields included) on an open or unknown session: an answer, no raise."""
    server, _ = server_for()
    peer = Peer(server)
    if opened:
        peer.send(1, OPEN, PARAM_FILE, session=payload[2] if len(payload) > 2 else 0)
    replies = peer.send_raw(payload) + peer.poll(1.0) + peer.poll(2.0)
    fields = HEADER.unpack_from(payload.ljust(251, b"\x00"))
    seq, opcode = fields[0], fields[2]
    if opcode in (ACK, NAK):
        assert replies == []
        return
    assert replies, "every request gets an answer"
    assert all(r.req_opcode == opcode and r.target == peer.ids for r in replies)
    assert [r.seq for r in replies] == [(seq + 1 + k) & 0xFFFF for k in range(len(replies))]


def test_names_that_share_long_prefixes_or_are_prefixes_decode() -> None:
    """A name sharing all but its last character with the one before, or a prefix of it, decodes."""
    names = ["ABCDEFGHIJKLMNOP", "ABCDEFGHIJKLMNOQ", "ABCDEFGHIJKLMNO", "ABC", "ABCD", "B"]
    specs = [ParamSpec(n, float(i), -10.0, 10.0, integer=i % 2 == 1) for i, n in enumerate(names)]
    server, store = server_for(specs)
    assert store.set("ABC", -7.0)
    decoded = ftp_param_decode(Peer(server).download(PARAM_FILE + b"?withdefaults=1"))
    assert decoded is not None
    assert [(n.decode(), v) for n, v, _ in decoded.params] == [(n, store.get(n)) for n in names]
    assert [(n.decode(), v) for n, v, _ in decoded.defaults] == [(s.name, s.default) for s in specs]
