"""A read-only MAVLink FTP server (FILE_TRANSFER_PROTOCOL) for the packed parameter file.

MAVProxy and QGroundControl ask an ArduPilot for `@PARAM/param.pck?withdefaults=1` over FTP before
they fall back to PARAM_REQUEST_LIST; a vehicle that stays silent costs them a time-out of several
seconds. This server answers that flow at once and refuses everything else at once:

- served: OpenFileRO, ReadFile, BurstReadFile, TerminateSession, ResetSessions and CalcFileCRC32 of
  `@PARAM/param.pck` (any `?start=&count=&withdefaults=` query, see `param_pack`), ListDirectory of
  `/` and `@PARAM`, and None (ACKed, as the spec says);
- refused with a NAK: other paths (FileNotFound), a bad query (FailErrno EINVAL), writes, renames
  and anything unknown (UnknownCommand), reads on a session with no open file (InvalidSession),
  sizes out of range (InvalidDataSize), reads at or past the end (EOF), a full session table
  (NoSessionsAvailable). ACK/NAK opcodes sent *to* us are ignored (answering them could start a
  loop between two servers).

Sessions are keyed by (link, client system, client component, session byte) and the reply echoes
the client's session byte, so both client styles work: MAVProxy picks its own session numbers and
routes replies by them, QGroundControl opens with 0 and uses whatever the ACK carries. A file is
a snapshot taken at open. Replies carry the request's sequence number plus one (burst packets
count on from there); a request repeated with the same bytes gets the same reply again (the spec's
retry rule), and a repeated burst request re-sends the burst from the snapshot.

Bursts run in `poll(now_s)`: `BURST_CHUNK` packets per burst at most every `BURST_INTERVAL_S`,
about 125 kB/s per burst, so a long file does not land on a UDP receiver in one go (ArduPilot
likewise spaces burst packets on links without flow control). Pure: messages in, messages out,
the clock passed in.
"""

from __future__ import annotations

import struct
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.mavlink import param_pack
from vehicle.mavlink.codec import Message
from vehicle.model import ParamStore

M = mavlink2
LinkId = Hashable
SessionKey = tuple[LinkId, int, int, int]  # link, client system, client component, session byte

PAYLOAD_LEN = 251
DATA_MAX = PAYLOAD_LEN - 12
PARAM_FILE = "@PARAM/param.pck"
BURST_CHUNK = 10  # packets per burst per poll
BURST_INTERVAL_S = 0.02  # between chunks of one burst
MAX_SESSIONS = 16  # session entries (open files and remembered replies) across all links
MAX_CLIENT_SESSIONS = 4  # of those one client (link, system, component) holds: its oldest goes
MIN_BURST_BLOCK = 64  # a smaller requested packet size is raised to this (bounds a burst's packets)
SESSION_BUSY_S = 3.0  # an open session younger than this is not taken over
SESSION_EXPIRE_S = 20.0  # idle entries are forgotten
EINVAL = 22
_HEADER = struct.Struct("<HBBBBBxI")  # seq, session, opcode, size, req_opcode, burst_complete, pad, offset
_BURST = M.MAV_FTP_OPCODE_BURSTREADFILE
_READS = frozenset({M.MAV_FTP_OPCODE_READFILE, _BURST})
_SIZE = struct.Struct("<I")


@dataclass(frozen=True, slots=True)
class FtpPayload:
    """The FILE_TRANSFER_PROTOCOL payload: a 12-byte header, then up to 239 bytes of data."""

    seq: int
    session: int
    opcode: int
    size: int = 0
    req_opcode: int = 0
    burst_complete: bool = False
    offset: int = 0
    data: bytes = b""

    @classmethod
    def decode(cls, payload: Sequence[int] | bytes) -> FtpPayload:
        """Any payload decodes (short ones read as zero-filled, as MAVLink 2 truncation implies)."""
        raw = bytes(payload[:PAYLOAD_LEN]).ljust(PAYLOAD_LEN, b"\x00")
        seq, session, opcode, size, req_opcode, burst, offset = _HEADER.unpack_from(raw)
        return cls(seq, session, opcode, size, req_opcode, burst != 0, offset, raw[_HEADER.size :])

    def encode(self) -> list[int]:
        """The 251 payload bytes, as pymavlink's `file_transfer_protocol_encode` wants them."""
        header = _HEADER.pack(
            self.seq & 0xFFFF,
            self.session,
            self.opcode,
            self.size,
            self.req_opcode,
            int(self.burst_complete),
            self.offset & 0xFFFFFFFF,
        )
        return list((header + self.data[:DATA_MAX]).ljust(PAYLOAD_LEN, b"\x00"))

    @property
    def text(self) -> str | None:
        """The data as a path: the first `size` bytes up to a NUL; None if empty or not ASCII."""
        raw = self.data[: self.size].split(b"\x00", 1)[0]
        return raw.decode("ascii") if raw and raw.isascii() else None


@dataclass(slots=True)
class FtpStats:
    requests: int = 0
    naks: int = 0
    repeats: int = 0  # requests answered again from the remembered reply
    ignored: int = 0  # ACK/NAK opcodes received


@dataclass(slots=True)
class _Session:
    active_s: float
    file: bytes | None = None
    last_request: bytes = b""  # the raw payload, to recognise a retry
    last_reply: FtpPayload | None = None


@dataclass(slots=True)
class _Burst:
    seq: int  # of the next packet
    offset: int
    block: int
    due_s: float


class FtpServer:
    """Read-only FTP of `@PARAM/param.pck` built from `store`, for any number of links."""

    def __init__(self, store: ParamStore, mav: mavlink2.MAVLink) -> None:
        self._store = store
        self._mav = mav
        self._sessions: dict[SessionKey, _Session] = {}  # insertion order = least recently used first
        self._bursts: dict[SessionKey, _Burst] = {}
        self.stats = FtpStats()

    def message_ids(self) -> tuple[int, ...]:
        return (M.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL,)

    @property
    def busy(self) -> bool:
        """A burst is being sent."""
        return bool(self._bursts)

    def close_link(self, link: LinkId) -> None:
        for key in [k for k in self._sessions if k[0] == link]:
            self._drop(key)

    # requests ---------------------------------------------------------------------------------
    def handle(self, link: LinkId, msg: Message, now_s: float) -> list[Message]:
        """Replies to one request (a burst's packets come from `poll`)."""
        raw = bytes(msg.payload)
        req = FtpPayload.decode(raw)
        if req.opcode in (M.MAV_FTP_OPCODE_ACK, M.MAV_FTP_OPCODE_NAK):
            self.stats.ignored += 1
            return []
        self.stats.requests += 1
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        key: SessionKey = (link, *peer, req.session)
        self._expire(now_s)
        session = self._sessions.get(key)
        if session is not None:
            session.active_s = now_s
            self._sessions[key] = self._sessions.pop(key)  # most recently used last
            if req.opcode not in _READS and raw == session.last_request:
                self.stats.repeats += 1
                return self._send(peer, session.last_reply)
        reply = self._answer(key, session, req, now_s)
        session = self._sessions.get(key)  # an open may have made one
        if session is not None and req.opcode not in _READS:
            session.last_request, session.last_reply = raw, reply
        return self._send(peer, reply)

    def _answer(
        self, key: SessionKey, session: _Session | None, req: FtpPayload, now_s: float
    ) -> FtpPayload | None:
        """Only OpenFileRO makes a session entry; everything else is answered from what exists."""
        op = req.opcode
        if req.size > DATA_MAX:
            return self._nak(req, M.MAV_FTP_ERR_INVALIDDATASIZE)
        if op == M.MAV_FTP_OPCODE_NONE:
            return self._ack(req)
        if op == M.MAV_FTP_OPCODE_RESETSESSION:
            for other in [k for k in self._sessions if k[:3] == key[:3]]:
                self._close(other)
            return self._ack(req)
        if op == M.MAV_FTP_OPCODE_TERMINATESESSION:
            self._close(key)  # an unknown session is already closed: ACK all the same
            return self._ack(req)
        if op == M.MAV_FTP_OPCODE_LISTDIRECTORY:
            return self._list(req)
        if op == M.MAV_FTP_OPCODE_CALCFILECRC:
            found = self._resolve(req)
            if isinstance(found, FtpPayload):
                return found
            return self._ack(req, _SIZE.pack(param_pack.ardupilot_crc32(found)))
        if op == M.MAV_FTP_OPCODE_OPENFILERO:
            return self._open(key, session, req, now_s)
        file = session.file if session is not None else None
        if op == M.MAV_FTP_OPCODE_READFILE:
            return self._read(file, req)
        if op == _BURST:
            return self._start_burst(key, file, req, now_s)
        return self._nak(req, M.MAV_FTP_ERR_UNKNOWNCOMMAND)  # writes, renames, newer opcodes

    def _open(self, key: SessionKey, session: _Session | None, req: FtpPayload, now_s: float) -> FtpPayload:
        """Snapshot the file into the session. Opening again on the same session (a client that
        restarted) replaces the snapshot: nothing is held that a second open could leak."""
        found = self._resolve(req)
        if isinstance(found, FtpPayload):
            return found
        if session is None:
            session = self._claim(key, now_s)
            if session is None:
                return self._nak(req, M.MAV_FTP_ERR_NOSESSIONSAVAILABLE)
        self._bursts.pop(key, None)
        session.file = found
        return self._ack(req, _SIZE.pack(len(found)))

    def _read(self, file: bytes | None, req: FtpPayload) -> FtpPayload:
        if file is None:
            return self._nak(req, M.MAV_FTP_ERR_INVALIDSESSION)
        if req.size == 0:
            return self._nak(req, M.MAV_FTP_ERR_INVALIDDATASIZE)
        if req.offset >= len(file):
            return self._nak(req, M.MAV_FTP_ERR_EOF, offset=req.offset)
        data = file[req.offset : req.offset + req.size]
        return self._ack(req, data, offset=req.offset)

    def _start_burst(
        self, key: SessionKey, file: bytes | None, req: FtpPayload, now_s: float
    ) -> FtpPayload | None:
        """Start (or restart) a burst; its packets come from `poll`, the first ones right away."""
        self._bursts.pop(key, None)
        if file is None:
            return self._nak(req, M.MAV_FTP_ERR_INVALIDSESSION)
        if req.offset >= len(file):
            return self._nak(req, M.MAV_FTP_ERR_EOF, offset=req.offset)
        # ArduPilot: the size asks for smaller packets (slow radios); not below MIN_BURST_BLOCK,
        # so one request of size 1 cannot ask for a packet per byte of the file
        block = max(req.size, MIN_BURST_BLOCK) if req.size else DATA_MAX
        self._bursts[key] = _Burst((req.seq + 1) & 0xFFFF, req.offset, block, now_s)
        return None

    def _list(self, req: FtpPayload) -> FtpPayload:
        """Directory entries from entry number `offset`: "D<name>" or "F<name>\\t<size>", NUL-ended."""
        path = (req.text or "").strip("/")
        if path == "":
            entries = ["D@PARAM"]
        elif path == PARAM_FILE.split("/")[0]:
            file = self._param_file(param_pack.PackQuery())
            entries = [f"F{PARAM_FILE.split('/')[1]}\t{len(file or b'')}"]
        else:
            return self._nak(req, M.MAV_FTP_ERR_FILENOTFOUND)
        data = b""
        for entry in entries[req.offset :]:
            item = entry.encode("ascii") + b"\x00"
            if len(data) + len(item) > DATA_MAX:
                break
            data += item
        if not data:
            return self._nak(req, M.MAV_FTP_ERR_EOF, offset=req.offset)
        return self._ack(req, data, offset=req.offset)

    def _resolve(self, req: FtpPayload) -> bytes | FtpPayload:
        """The file a path names (a snapshot), or the NAK that refuses it."""
        if req.size == 0:
            return self._nak(req, M.MAV_FTP_ERR_INVALIDDATASIZE)
        path, _, query_text = (req.text or "").lstrip("/").partition("?")
        if path != PARAM_FILE:
            return self._nak(req, M.MAV_FTP_ERR_FILENOTFOUND)
        query = param_pack.parse_query(query_text)
        file = None if query is None else self._param_file(query)
        if file is None:
            return self._nak(req, M.MAV_FTP_ERR_FAILERRNO, errno=EINVAL)  # as ArduPilot refuses a bad query
        return file

    def _param_file(self, query: param_pack.PackQuery) -> bytes | None:
        return param_pack.pack(param_pack.entries_from_store(self._store), query)

    # bursts -----------------------------------------------------------------------------------
    def poll(self, now_s: float) -> list[tuple[LinkId, Message]]:
        """The next chunk of every burst that is due."""
        out: list[tuple[LinkId, Message]] = []
        for key, burst in list(self._bursts.items()):
            if now_s < burst.due_s:
                continue
            session = self._sessions.get(key)
            if session is None or session.file is None:
                del self._bursts[key]
                continue
            session.active_s = now_s
            peer = (key[1], key[2])
            for reply in self._burst_chunk(key, burst, session.file, now_s):
                out.extend((key[0], msg) for msg in self._send(peer, reply))
        return out

    def _burst_chunk(self, key: SessionKey, burst: _Burst, file: bytes, now_s: float) -> list[FtpPayload]:
        """Up to BURST_CHUNK packets; the burst ends with a short packet marked complete, or with
        an EOF NAK when the file ends exactly on a packet boundary (ArduPilot's two endings)."""
        replies: list[FtpPayload] = []
        session = key[3]
        for _ in range(BURST_CHUNK):
            data = file[burst.offset : burst.offset + burst.block]
            last = len(data) < burst.block
            if data:
                reply = _response(burst.seq, session, _BURST, M.MAV_FTP_OPCODE_ACK, data, burst.offset, last)
            else:
                eof = bytes([M.MAV_FTP_ERR_EOF])
                reply = _response(burst.seq, session, _BURST, M.MAV_FTP_OPCODE_NAK, eof, burst.offset)
                self.stats.naks += 1
            replies.append(reply)
            burst.seq = (burst.seq + 1) & 0xFFFF
            burst.offset += len(data)
            if last:
                del self._bursts[key]
                return replies
        burst.due_s = now_s + BURST_INTERVAL_S
        return replies

    # sessions ---------------------------------------------------------------------------------
    def _claim(self, key: SessionKey, now_s: float) -> _Session | None:
        """A new entry; when the table is full the least recently used entry without an open file,
        else one idle for SESSION_BUSY_S, makes room. None: every entry is an open, busy session.
        A client already holding MAX_CLIENT_SESSIONS gives up its own least recently used one,
        so one client cannot lock the table for everyone."""
        own = [k for k in self._sessions if k[:3] == key[:3]]
        if len(own) >= MAX_CLIENT_SESSIONS:
            self._drop(own[0])
        if len(self._sessions) >= MAX_SESSIONS:
            victims = [k for k, s in self._sessions.items() if s.file is None]
            victims += [k for k, s in self._sessions.items() if now_s - s.active_s >= SESSION_BUSY_S]
            if not victims:
                return None
            self._drop(victims[0])
        session = self._sessions[key] = _Session(now_s)
        return session

    def _expire(self, now_s: float) -> None:
        for key in [k for k, s in self._sessions.items() if now_s - s.active_s > SESSION_EXPIRE_S]:
            self._drop(key)

    def _close(self, key: SessionKey) -> None:
        """Close the file (the entry stays, to answer a repeated request)."""
        self._bursts.pop(key, None)
        session = self._sessions.get(key)
        if session is not None:
            session.file = None

    def _drop(self, key: SessionKey) -> None:
        self._sessions.pop(key, None)
        self._bursts.pop(key, None)

    # replies ----------------------------------------------------------------------------------
    def _ack(self, req: FtpPayload, data: bytes = b"", *, offset: int = 0) -> FtpPayload:
        return _response(req.seq + 1, req.session, req.opcode, M.MAV_FTP_OPCODE_ACK, data, offset)

    def _nak(self, req: FtpPayload, error: int, *, errno: int | None = None, offset: int = 0) -> FtpPayload:
        self.stats.naks += 1
        data = bytes([error]) if errno is None else bytes([error, errno])
        return _response(req.seq + 1, req.session, req.opcode, M.MAV_FTP_OPCODE_NAK, data, offset)

    def _send(self, peer: tuple[int, int], reply: FtpPayload | None) -> list[Message]:
        if reply is None:
            return []
        return [self._mav.file_transfer_protocol_encode(0, peer[0], peer[1], reply.encode())]


def _response(
    seq: int, session: int, req_opcode: int, opcode: int, data: bytes, offset: int, complete: bool = False
) -> FtpPayload:
    return FtpPayload(seq & 0xFFFF, session, opcode, len(data), req_opcode, complete, offset, data)
