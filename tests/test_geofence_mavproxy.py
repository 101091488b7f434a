"""MAVProxy's `fence` module against a real `python -m vehicle`: it uploads a fence file over the
mission protocol (MAV_MISSION_TYPE_FENCE) and `fence list` shows what the vehicle serves back."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.consoles import mavproxy
from tests.mavlink_support import vehicle_process

HOME = (47.0, 8.0)


def test_mavproxy_fence_load_and_list(tmp_path: Path) -> None:
    vid = 41
    lat, lon = HOME
    corners = [
        (lat - 0.02, lon - 0.03),
        (lat - 0.02, lon + 0.03),
        (lat + 0.02, lon + 0.03),
        (lat + 0.02, lon - 0.03),
    ]
    rows = [f"{k}\t0\t0\t5001\t4\t0\t0\t0\t{a:.7f}\t{b:.7f}\t0\t1" for k, (a, b) in enumerate(corners)]
    (tmp_path / "fence.txt").write_text("QGC WPL 110\n" + "\n".join(rows) + "\n")
    with vehicle_process(vid, speedup=4.0) as vp:
        console = mavproxy(vp.tcp, tmp_path, "log,fence,param,misc")
        try:
            console.expect(rf"online system {vid}")
            console.send("fence load fence.txt")
            console.expect(r"Sent all 4 fence")
            console.send("fence list")
            listed = [console.expect(r"^5001 0 ") for _ in corners]
        finally:
            console.close()
    assert [float(line.split()[2]) for line in listed] == pytest.approx([a for a, _ in corners], abs=2e-7)
    assert all("p1=4.0" in line for line in listed)
    assert vp.returncode == 0 and "Traceback" not in vp.stderr
