"""Lockstep flights with MAVLink signing required on every vehicle (`swarm run --mavlink-signing`):
the companions fly the formation through signed links, the tlogs hold no signatures, and a
companion that does not sign cannot fly its vehicle at all."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import pytest
from pymavlink import mavutil

from companion.agent import CompanionAgent
from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from swarm.report import mavlink_signing_report

SCENARIO = {
    "name": "signed-three",
    "aircraft": {"count": 3, "initial": {"positions": [[0, 0], [0, 250], [0, 500]]}},
    "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
}


def _run(
    tmp_path: Path | None = None,
    max_time_s: float = 400.0,
    airframe: Literal["jsbsim", "kinematic"] = "kinematic",
) -> LockstepRun:
    options = RunOptions(
        hold_s=20.0, max_time_s=max_time_s, airframe=airframe, mavlink_signing=True, out_dir=tmp_path
    )
    return LockstepRun(parse_scenario(SCENARIO), options)


@pytest.mark.parametrize("airframe", ["kinematic", "jsbsim"])
def test_formation_flown_with_signing_required_ends_done(tmp_path: Path, airframe: str) -> None:
    run = _run(tmp_path, airframe=airframe)  # type: ignore[arg-type]
    run.run()
    assert [r.status for r in run.records] == ["done"]
    report = mavlink_signing_report(run)
    seconds = len(run.nodes) * run.now_s  # each companion beats 1 Hz, each vehicle sends >= 5 Hz position
    assert report["vehicles"]["signed"] > 0.9 * seconds and report["companions"]["signed"] > 4.5 * seconds
    for side in ("vehicles", "companions"):
        assert (
            report[side]["unsigned_accepted"] == 0
            and sum(report[side][k] for k in ("unsigned_rejected", "bad_signature", "replayed", "stale")) == 0
        ), report
    for node in run.nodes:
        assert node.endpoint.signing is not None and node.agent.link.signing is not None
        log = mavutil.mavlink_connection(str(tmp_path / "tlogs" / f"aircraft-{node.id}.tlog"))
        kinds = set()
        try:
            while (msg := log.recv_msg()) is not None:
                assert not msg.get_msgbuf()[2] & 0x01, "a signed frame in the tlog"
                kinds.add(msg.get_type())
        finally:
            log.close()
        assert {"GLOBAL_POSITION_INT", "MISSION_ITEM_INT", "COMMAND_LONG"} <= kinds


def test_companions_that_do_not_sign_cannot_fly_their_vehicles() -> None:
    run = _run(max_time_s=120.0)
    for node in run.nodes:  # the same companions, without the key
        node.agent = CompanionAgent(node.agent.config, shared=run.shared_work)
    run.run()
    assert [r.status for r in run.records] != ["done"]
    report = mavlink_signing_report(run)
    assert report["vehicles"]["unsigned_rejected"] > 100 and report["vehicles"]["signed"] == 0
    assert all(len(n.aircraft.mission()) == 0 for n in run.nodes), "no mission got through"
