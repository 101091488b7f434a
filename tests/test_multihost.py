"""A live swarm across hosts: network namespaces as hosts on one Linux bridge, three hosts with
four aircraft each and the ground station on a fourth, one `swarm up --host-file` per host
(tests/multihost_support.py). Both switches are done with the kernel dropping 20 % of every
host's bus packets, over subnet broadcast and again over Zenoh (peers by multicast scouting).
Root only (skipped otherwise); the namespaces and the bridge are removed afterwards.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from multihost_support import SHAPES, fly
from netns_hosts import usable

LOSS = 0.2
HOLD_ERROR_MAX_M = 20.0  # the ground station's view: telemetry a few tenths of a second apart


@pytest.mark.slow
@pytest.mark.parametrize("transport", ["udp", "zenoh"])
def test_three_hosts_fly_both_switches_with_kernel_loss(transport: str, tmp_path: Path) -> None:
    if (why := usable()) is not None:
        pytest.skip(f"network namespaces: {why}")
    flight = fly(transport, LOSS, tmp_path)
    assert len(flight.switch_s) == len(SHAPES)
    assert all(count > 0 for count in flight.dropped.values()), flight.dropped  # the kernel did drop
    assert flight.error_rms_m and flight.error_max_m, "no formation figures over the hold"
    assert sorted(flight.error_max_m)[len(flight.error_max_m) // 2] <= HOLD_ERROR_MAX_M, flight.summary()
