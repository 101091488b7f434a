"""The packed parameter file `@PARAM/param.pck` (ArduPilot's format), built from a parameter store.

Consoles that speak to ArduPilot fetch this one file over MAVLink FTP instead of streaming one
PARAM_VALUE per parameter. Layout, little-endian:

- header: uint16 magic (0x671b; 0x671c when defaults were asked for), uint16 number of entries in
  this file, uint16 number of parameters the vehicle has;
- one entry per parameter, in the store's order (the `param_index` order of PARAM_VALUE):
  a byte with the type in the low nibble (1 int8, 2 int16, 3 int32, 4 float) and flags in the high
  nibble (bit 0: a default follows the value), a byte with how many leading name characters are
  shared with the previous entry (low nibble, 0..15) and how many follow minus one (high nibble),
  those following characters, the value, and the default when flagged.

Floats are float32 and integer parameters int32, the types and values PARAM_REQUEST_LIST reports.
With defaults, only a parameter whose value differs from its default carries one (a reader takes
the others' value as their default), as ArduPilot does.

ArduPilot packs while it reads and inserts zero bytes so that no value straddles a read block
(a block read again later must not join halves of two different values). The file here is a
snapshot taken when the client opens it, so every re-read returns the same bytes whatever the
block size; it needs no padding, and readers (which skip zero bytes between entries) see none.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

from vehicle.model import ParamStore

MAGIC = 0x671B
MAGIC_WITH_DEFAULTS = 0x671C
TYPE_INT32 = 3
TYPE_FLOAT = 4
FLAG_DEFAULT = 0x1
_HEADER = struct.Struct("<HHH")
_VALUE = {TYPE_INT32: struct.Struct("<i"), TYPE_FLOAT: struct.Struct("<f")}
_MAX_SHARED = 15  # four bits
_MAX_NAME = 16  # the MAVLink parameter name limit
_COUNT_LIMIT = 0xFFFF  # header counts are uint16


@dataclass(frozen=True, slots=True)
class PackQuery:
    """What the query string after `param.pck?` asked for; `count` 0 means "to the end"."""

    start: int = 0
    count: int = 0
    with_defaults: bool = False


@dataclass(frozen=True, slots=True)
class PackEntry:
    """One parameter as it goes into the file."""

    name: str
    value: float
    default: float
    integer: bool


def parse_query(query: str) -> PackQuery | None:
    """`start=N&count=C&withdefaults=0|1` in any order (keys we do not know are ignored);
    None when a known key has a value out of range, which the server refuses to open."""
    fields = {"start": 0, "count": 0, "withdefaults": 0}
    for part in query.split("&"):
        key, _, text = part.partition("=")
        if key not in fields:
            continue
        if not text.isascii() or not text.isdigit():
            return None
        fields[key] = int(text)
    if fields["start"] >= _COUNT_LIMIT or fields["count"] >= _COUNT_LIMIT or fields["withdefaults"] > 1:
        return None
    return PackQuery(fields["start"], fields["count"], fields["withdefaults"] == 1)


def entries_from_store(store: ParamStore) -> list[PackEntry]:
    """The store's parameters with their current values, in PARAM_VALUE index order."""
    return [PackEntry(s.name, float(store.get(s.name)), float(s.default), s.integer) for s in store.specs()]


def pack(entries: Sequence[PackEntry], query: PackQuery = PackQuery()) -> bytes | None:
    """The file's bytes, or None when `query.start` is past the last parameter."""
    total = min(len(entries), _COUNT_LIMIT)
    if query.start >= total:
        return None
    chosen = entries[query.start : total]
    if query.count:
        chosen = chosen[: query.count]
    magic = MAGIC_WITH_DEFAULTS if query.with_defaults else MAGIC
    out = bytearray(_HEADER.pack(magic, len(chosen), total))
    previous = b""
    for entry in chosen:
        name = entry.name.encode("ascii", "replace")[:_MAX_NAME] or b"?"  # 1..16 bytes fit the nibbles
        shared = _shared_prefix(previous, name)
        suffix = name[shared:]
        kind = _kind(entry)
        value = _VALUE[kind].pack(_wire_number(kind, entry.value))
        default = _VALUE[kind].pack(_wire_number(kind, entry.default))
        flags = FLAG_DEFAULT if query.with_defaults and default != value else 0
        out.append(kind | flags << 4)
        out.append(shared | (len(suffix) - 1) << 4)
        out += suffix + value + (default if flags else b"")
        previous = name
    return bytes(out)


def ardupilot_crc32(data: bytes) -> int:
    """The CRC32 CalcFileCRC32 reports, as ArduPilot computes it: the reflected CRC-32 table from a
    zero seed with no final inversion (zlib's crc32 with its own seed and inversion undone)."""
    return zlib.crc32(data, 0xFFFFFFFF) ^ 0xFFFFFFFF


def _shared_prefix(previous: bytes, name: bytes) -> int:
    """Leading bytes to take from the previous name: at most 15, and at least one byte is sent
    (a name that is a prefix of the one before still sends its last character)."""
    shared = 0
    limit = min(len(previous), len(name) - 1, _MAX_SHARED)
    while shared < limit and previous[shared] == name[shared]:
        shared += 1
    return shared


def _kind(entry: PackEntry) -> int:
    """int32 for integer parameters that fit it, float otherwise (as PARAM_VALUE types them)."""
    if entry.integer and all(-(2**31) <= v < 2**31 for v in (entry.value, entry.default)):
        return TYPE_INT32
    return TYPE_FLOAT


def _wire_number(kind: int, value: float) -> float | int:
    return int(value) if kind == TYPE_INT32 else value
