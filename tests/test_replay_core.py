"""station.replay, the pure core of replays: tracks resampled with the last value held, the
commands' states at any instant, the formation in effect, figures at every sample, the JSON."""

from __future__ import annotations

import json
import math

import pytest

from companion.net.commands import Avoid, Drop, Faults, Formation, Rtl, Switch
from station.replay import (
    CommandHistory,
    CommandRow,
    Grid,
    Known,
    ReportedCommand,
    Setting,
    TrackBuilder,
    build_timeline,
    commands_at,
    flights_in_effect,
    overlay_changes,
    run_commands,
)
from station.scenario import Origin
from vehicle.geo import LocalFrame

T0 = 1_767_225_600.0
ORIGIN = Origin(lat=47.0, lon=8.0, alt_m=0.0)
FRAME = LocalFrame(47.0, 8.0)
COLUMN = Formation(shape="column", spacing_m=100.0, heading_deg=0.0)


def at(x_m: float, y_m: float, **fields: object) -> Known:
    lat, lon = FRAME.to_geodetic(x_m, y_m)
    values: dict[str, object] = {"alt_msl_m": 300.0, "alt_m": 300.0, "armed": True, "mode": "AUTO"}
    values.update(fields)
    return Known(lat=lat, lon=lon, **values)  # type: ignore[arg-type]


def test_a_grid_holds_the_rate_until_the_budget_then_spreads() -> None:
    grid = Grid.spanning(T0, T0 + 10.0, 4)
    assert (grid.dt_s, grid.count) == (0.5, 21) and grid.end_unix_s == T0 + 10.0
    hour = Grid.spanning(T0, T0 + 3600.0, 50)
    assert hour.count == 7201 and hour.dt_s == 0.5  # 360 050 aircraft-samples: within the budget
    long = Grid.spanning(T0, T0 + 36_000.0, 50, budget=100_000)
    assert long.count == 2000 and long.dt_s == pytest.approx(36_000.0 / 1999)
    assert Grid.spanning(T0, T0, 3).count == 1


def test_a_track_holds_the_last_value_from_its_stamp_on() -> None:
    grid = Grid(T0, 0.5, 6)  # samples at 0, 0.5, ..., 2.5 s
    builder = TrackBuilder(7, grid)
    first, second = at(0.0, 0.0), at(0.0, 60.0, mode="RTL")
    shown: Known | None = None  # the state before each message, as the shell drives it
    for stamp, known in ((0.3, first), (1.5, second)):
        builder.seen(T0 + stamp)
        if builder.pending_before(T0 + stamp):
            builder.hold(shown, T0 + stamp)
        shown = known
    track = builder.finish(second)
    # nothing before the first message; a message stamped on a sample shows at that sample
    assert track.known == (None, first, first, second, second, second)
    assert track.last_seen_unix_s == (None, T0 + 0.3, T0 + 0.3, T0 + 1.5, T0 + 1.5, T0 + 1.5)
    assert builder.sample_of(T0 + 1.5) == 3 and builder.sample_of(T0 + 1.51) == 4
    assert builder.sample_of(T0 - 5.0) == 0 and builder.sample_of(T0 + 99.0) == 6


def history(
    command_id: int, *rows: tuple[float, str], spec: object = None, members: tuple[int, ...] = ()
) -> CommandHistory:
    return CommandHistory(
        command_id,
        "switch" if spec is None else spec.command,  # type: ignore[attr-defined]
        None,
        tuple(CommandRow(t, s, members=members if s != "queued" else ()) for t, s in rows),
        spec,  # type: ignore[arg-type]
    )


def test_the_commands_panel_at_an_instant() -> None:
    one = history(1, (0.0, "queued"), (2.0, "sent"), (5.0, "executing"), (40.0, "done"))
    two = history(2, (0.0, "queued"), (40.0, "sent"), (60.0, "failed"))
    three = history(3, (50.0, "queued"), (51.0, "cancelled"))
    commands = [one, two, three]
    assert commands_at(commands, -1.0) == []
    assert [(r["id"], r["status"]) for r in commands_at(commands, 10.0)] == [(2, "queued"), (1, "executing")]
    assert [(r["id"], r["status"]) for r in commands_at(commands, 50.5)] == [
        (3, "queued"),
        (2, "sent"),
        (1, "done"),
    ]
    late = commands_at(commands, 1e9)
    assert [(r["id"], r["status"]) for r in late] == [(3, "cancelled"), (2, "failed"), (1, "done")]
    assert set(late[0]) == {
        "id",
        "kind",
        "status",
        "reason",
        "queued_behind",
        "comm_rounds",
        "planned_arrival_s",
        "members",
        "reporting_aircraft",
        "scenario_id",
    }  # the live frame's command row
    assert len(commands_at([history(i, (float(i), "queued")) for i in range(30)], 100.0)) == 20


def test_the_formation_in_effect_follows_the_commands_sent() -> None:
    v = Switch(formation=Formation(shape="v"))
    drop = Drop(aircraft=[3])
    line = Switch(formation=Formation(shape="line_abreast"))
    commands = [
        history(1, (0.0, "queued"), (1.0, "sent"), (30.0, "done"), spec=v, members=(1, 2, 3)),
        history(2, (0.0, "queued"), (40.0, "executing"), (50.0, "done"), spec=drop, members=(1, 2)),
        history(3, (0.0, "queued"), (60.0, "failed"), spec=line),  # never sent: changes nothing
    ]
    flights = flights_in_effect(commands)
    assert [(t, f.command_id, f.formation, f.members) for t, f in flights] == [
        (1.0, 1, v.formation, frozenset({1, 2, 3})),
        (40.0, 2, v.formation, frozenset({1, 2})),  # a drop without a formation keeps the one before
    ]


def test_a_timeline_measures_every_sample_and_leaves_stale_aircraft_out() -> None:
    grid = Grid(T0, 1.0, 4)
    tracks = []
    for ident, y in ((1, 0.0), (2, -100.0), (3, -260.0)):
        builder = TrackBuilder(ident, grid)
        known = at(0.0, y, groundspeed_mps=30.0, heading_deg=0.0, control="swarm")
        builder.seen(T0 - 0.1)
        if ident == 3:  # silent from 0 on: stale from the 4th second
            tracks.append(builder.finish(known))
            continue
        for k in range(1, 4):
            builder.seen(T0 + k - 0.1)
        tracks.append(builder.finish(known))
    switch = history(5, (0.0, "queued"), (0.5, "sent"), spec=Switch(formation=COLUMN), members=(1, 2, 3))
    setting = Setting("run", "test", "run", ORIGIN, safe_distance_m=50.0, vertical_separation_m=30.0)
    timeline = build_timeline(setting, grid, tracks, [switch])
    assert timeline.figure_command == [None, 5, 5, 5]
    first, later, stale = timeline.figures[0], timeline.figures[1], timeline.figures[3]
    assert first.formation_error_max_m is None  # nothing sent yet: no formation to measure against
    assert first.closest_pair == (1, 2) and first.horizontal_m == pytest.approx(100.0, abs=0.01)
    assert later.formation_error_max_m == pytest.approx(40.0, abs=0.5)  # 260 m where the column has 200
    assert stale.closest_pair == (1, 2) and stale.formation_error_max_m == pytest.approx(0.0, abs=0.01)
    document = json.loads(json.dumps(timeline.to_json(), allow_nan=False))
    assert document["origin_source"] == "scenario" and document["count"] == 4
    row = document["aircraft"][1]
    assert row["y_m"] == [-100.0] * 4 and row["x_m"] == [0.0] * 4
    assert row["mode"] == [[0, "AUTO"]] and row["armed"] == [[0, True]]
    assert document["aircraft"][2]["last_seen_s"] == [0.1, 1.1, 2.1, 3.1]
    assert document["figures"]["closest_pair"][0] == [1, 2]
    assert timeline.figures_at(1)["command_id"] == 5 and timeline.figures_at(1)["safe_distance_m"] == 50.0


def test_without_a_scenario_the_origin_is_the_first_aircraft_home() -> None:
    grid = Grid(T0, 1.0, 2)
    home = Origin(lat=47.001, lon=8.0, alt_m=0.0)
    builder = TrackBuilder(2, grid)
    builder.seen(T0)
    track = builder.finish(at(0.0, 0.0, home=home))
    timeline = build_timeline(Setting("run", "t", "run", None), grid, [track], [])
    assert timeline.origin == home and timeline.origin_source == "home"
    y = timeline.aircraft[0].y_m[0]
    assert y is not None and y == pytest.approx(-111.2, abs=0.5)  # 0.001 deg of latitude south of home


def test_an_avoid_posted_on_its_own_replaces_the_obstacles_shown() -> None:
    base = {"area": None, "obstacles": [], "geofence": {"circle": {"center": [0, 0], "radius_m": 5000}}}
    avoid = Avoid.model_validate(
        {
            "area": {"center": [100, 100], "length_m": 500, "width_m": 400},
            "obstacles": [{"center": [100, 100], "radius_m": 50}],
            "reform": {"shape": "v"},
        }
    )
    posted = CommandHistory(9, "avoid", None, (CommandRow(12.0, "queued"),), avoid)
    changes = overlay_changes(base, [posted])
    assert [t for t, _ in changes] == [0.0, 12.0]
    assert changes[1][1]["geofence"] == base["geofence"] and changes[1][1]["obstacles"][0]["radius_m"] == 50


def test_a_run_folder_report_gives_each_command_its_states() -> None:
    reported = [
        {
            "command": "switch",
            "status": "done",
            "reason": None,
            "comm_rounds": 2,
            "members": [1, 2],
            "started_at_s": 0.0,
            "completed_at_s": 90.0,
        },
        {
            "command": "switch",
            "status": "superseded",
            "reason": "by 5",
            "comm_rounds": 1,
            "members": [1, 2],
            "started_at_s": 100.0,
            "completed_at_s": None,
        },
        {
            "command": "rtl",
            "status": "executing",
            "reason": None,
            "comm_rounds": 0,
            "members": [1, 2],
            "started_at_s": 120.0,
            "completed_at_s": None,
        },
    ]
    bare = run_commands([ReportedCommand.from_json(c) for c in reported], 200.0)
    assert [c.id for c in bare] == [1, 2, 3] and all(c.spec is None for c in bare)
    first, second, third = bare
    assert [(r.t_s, r.status) for r in first.rows] == [(0.0, "queued"), (0.0, "executing"), (90.0, "done")]
    assert first.rows[-1].comm_rounds == 2 and first.rows[-1].reporting_aircraft == 2
    assert second.rows[0].queued_behind == 1 and second.at(50.0).status == "queued"  # type: ignore[union-attr]
    assert [(r.t_s, r.status) for r in second.rows[1:]] == [(100.0, "executing"), (120.0, "superseded")]
    assert [(r.t_s, r.status) for r in third.rows] == [(0.0, "queued"), (120.0, "executing")]
    specs = [Switch(formation=COLUMN), Switch(formation=Formation(shape="v")), Drop(aircraft=[2])]
    entries = [Faults(loss=0.1), *specs[:2], Rtl()]
    full = run_commands([ReportedCommand.from_json(c) for c in reported], 200.0, entries, scenario_id="s")
    assert [(c.id, c.kind) for c in full] == [
        (1, "start"),
        (2, "faults"),
        (3, "switch"),
        (4, "switch"),
        (5, "rtl"),
    ]
    assert full[1].rows[-1].status == "done" and full[0].rows[-1].status == "executing"  # rtl still open
    assert full[3].rows[0].queued_behind == 3 and full[2].spec == specs[0]


def test_a_start_record_ends_with_its_entries() -> None:
    reported = [
        {
            "command": "switch",
            "status": "failed",
            "reason": "aircraft 2: lost",
            "members": [1, 2],
            "started_at_s": 0.0,
            "completed_at_s": 30.0,
        },
    ]
    start, switch = run_commands(
        [ReportedCommand.from_json(c) for c in reported], 60.0, [Switch(formation=COLUMN)]
    )
    assert [(r.t_s, r.status) for r in start.rows] == [(0.0, "executing"), (30.0, "failed")]
    assert start.rows[-1].reason == "command 2 (switch): aircraft 2: lost"
    assert math.isclose(switch.rows[-1].t_s, 30.0)
