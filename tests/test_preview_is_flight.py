"""The preview is the flight: `swarm plan` shows the missions the companions upload in `swarm run`.

For every paper scenario, the plan JSON of each command (planned by the same planner, with the
scenario's setup, for the instant the companions plan it) gives every aircraft's mission; the
companions' real uploads are read back from the run's tlogs (they log the uplink too) and
compared point by point: the first command within 1.5 m, with the same altitude layers; later
commands, which the preview plans from the previous command's planned end, within 25 m.

Why 1.5 m and not less for the first command: an airborne JSBSim start reaches the planning
instant 0.3-0.4 m ahead of the ideal straight flight and heading 90.03 deg, not 90; the obstacle
crossing's first turn is then held to exactly the 90 deg limit, so its leg north leans 0.03 deg
(1.1 m over 1.6 km). Every other first command agrees within 1 m (docs/planning.md).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER, PaperRun
from pymavlink import mavutil

from station.scenario import load_scenario
from swarm.plan_cmd import plan_command
from vehicle.geo import LocalFrame

COMPANION = 191
NAMES = sorted(p.stem for p in PAPER.glob("*.yaml"))


def uploaded_missions(tlog: str, frame: LocalFrame) -> list[tuple[float, np.ndarray]]:
    """(time, items x [x, y, alt]) of every complete mission the companion uploaded, in order."""
    log = mavutil.mavlink_connection(tlog)
    missions, items, count, started = [], {}, 0, 0.0
    try:
        while (msg := log.recv_match(type=["MISSION_COUNT", "MISSION_ITEM_INT"])) is not None:
            if msg.get_srcComponent() != COMPANION:
                continue
            if msg.get_type() == "MISSION_COUNT":
                items, count, started = {}, msg.count, msg._timestamp
                continue
            x, y = frame.to_local(msg.x * 1e-7, msg.y * 1e-7)
            items[msg.seq] = (x, y, msg.z)
            if count and len(items) == count:
                missions.append((started, np.array([items[k] for k in range(1, count)])))  # no home
                count = 0
    finally:
        log.close()
    return missions


@pytest.mark.slow
@pytest.mark.parametrize("name", NAMES)
def test_the_preview_of_every_command_is_the_mission_flown(name: str, paper_run: PaperRun) -> None:
    report, out = paper_run(name)
    scenario = load_scenario(PAPER / f"{name}.yaml")
    frame = LocalFrame(scenario.origin.lat, scenario.origin.lon)
    epoch = report["epoch_unix_s"]
    flown = {
        i: uploaded_missions(str(out / "tlogs" / f"aircraft-{i}.tlog"), frame)
        for i in range(1, 13)
        if (out / "tlogs" / f"aircraft-{i}.tlog").exists()
    }
    for k, command in enumerate(report["commands"], start=1):
        assert command["status"] == "done", command
        preview = plan_command(scenario, k)
        issued_s = command["started_at_s"]
        tolerance_m = 1.5 if k == 1 else 25.0
        for row in preview["aircraft"]:
            after = [m for t, m in flown[row["id"]] if t - epoch >= issued_s]
            assert after, f"command {k}: aircraft {row['id']} uploaded no mission after t = {issued_s}"
            mission = after[0]
            planned = np.array(row["mission"])
            assert mission.shape == planned.shape, (k, row["id"], mission.shape, planned.shape)
            gap = np.hypot(*(mission[:, :2] - planned[:, :2]).T)
            assert gap.max() <= tolerance_m, (k, row["id"], gap.round(2))
            assert np.allclose(mission[:, 2], planned[:, 2], atol=0.01), (k, row["id"])  # same layers
