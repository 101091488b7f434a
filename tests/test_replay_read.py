"""gcs.replay_read: a tlog onto a replay grid. What it decodes (only the newest of the frequent
kinds before each sample) gives the very state that decoding every record does; the span's
first record is found by bisection and nothing outside the span is read into the state."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
from replay_support import make_run_folder

from gcs.replay_read import PROBE_BYTES, known_of, read_track, records
from gcs.telemetry import AircraftTelemetry
from station.replay import Grid, Known
from vehicle.mavlink.tlog_read import STAMP_LEN, walk


@pytest.fixture(scope="module")
def tlog(tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, float, float]:
    out = tmp_path_factory.mktemp("read") / "out"
    report = make_run_folder(out)
    return (out / "tlogs" / "aircraft-2.tlog").read_bytes(), report["epoch_unix_s"], report["sim_time_s"]


def every_record(data: bytes, grid: Grid) -> list[Known | None]:
    """The state at each sample from decoding every record in order (what the live link does)."""
    telemetry = AircraftTelemetry(2)
    found, _ = walk(data, final=True)
    states: list[Known | None] = []
    seen = False
    k = 0
    for stamp, start, end in found:
        while k < grid.count and grid.unix_s(k) < stamp / 1e6:
            states.append(known_of(telemetry.state) if seen else None)
            k += 1
        seen |= bool(telemetry.feed(data[start + STAMP_LEN : end], stamp / 1e6, stamp / 1e6))
    states += [known_of(telemetry.state)] * (grid.count - k)
    return states


def test_decoding_the_newest_before_each_sample_is_decoding_everything(
    tlog: tuple[bytes, float, float],
) -> None:
    data, epoch, sim_time = tlog
    grid = Grid.spanning(epoch, epoch + sim_time, 1)
    track = read_track([(io.BytesIO(data), len(data))], 2, grid)
    expected = every_record(data, grid)
    assert len(track.known) == grid.count == len(expected)
    for k, (got, want) in enumerate(zip(track.known, expected, strict=True)):
        if want is None or want.lat is None:
            continue  # nothing of this aircraft decoded yet (the first record's a frame of its companion)
        assert got == want, k
    assert sum(k is not None and k.lat is not None for k in track.known) >= grid.count - 1


def test_a_span_in_the_middle_is_found_and_read_alone(tlog: tuple[bytes, float, float]) -> None:
    data, epoch, _ = tlog
    start_us, end_us = int((epoch + 100.0) * 1e6), int((epoch + 110.0) * 1e6)
    source = (io.BytesIO(data), len(data))
    got = [stamp for stamp, *_ in records(source, start_us, end_us)]
    found, _ = walk(data, final=True)
    assert got == [stamp for stamp, _, _ in found if start_us <= stamp <= end_us] and len(got) > 100
    reads: list[int] = []

    class Counting(io.BytesIO):
        def read(self, size: int | None = -1) -> bytes:
            chunk = super().read(size)
            reads.append(len(chunk))
            return chunk

    late = Grid.spanning(epoch + 150.0, epoch + 160.0, 1)
    track = read_track([(Counting(data), len(data))], 2, late)
    assert track.known[0] is not None and track.known[0].mode == "AUTO"
    # read: a few probes, then from the lead's first record on (to the end of the file, one chunk)
    lead_us = int((epoch + 140.0) * 1e6)
    offset = next(start for stamp, start, _ in found if stamp >= lead_us)
    assert offset > len(data) / 2
    assert sum(reads) <= len(data) - offset + 4 * PROBE_BYTES + 40 * PROBE_BYTES


def test_a_partial_record_at_the_end_is_left_out(tlog: tuple[bytes, float, float], tmp_path: Path) -> None:
    data, epoch, sim_time = tlog
    cut = data[: len(data) - 7]  # the last record half written
    grid = Grid.spanning(epoch, epoch + sim_time, 1)
    whole = read_track([(io.BytesIO(data), len(data))], 2, grid)
    partial = read_track([(io.BytesIO(cut), len(cut))], 2, grid)
    assert partial.known[:-2] == whole.known[:-2]
