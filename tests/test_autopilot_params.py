"""vehicle.params: specs, range checks, atomic JSON persistence."""

from __future__ import annotations

import json

import pytest

from vehicle.params import PARAM_SPECS, ParamError, Params


def test_every_name_fits_mavlink_and_every_default_is_in_range() -> None:
    for spec in PARAM_SPECS:
        assert len(spec.name) <= 16
        assert spec.min <= spec.default <= spec.max


def test_set_refuses_unknown_and_out_of_range() -> None:
    p = Params()
    assert not p.set("NO_SUCH_PARAM", 1.0)
    assert not p.set("TURN_RADIUS", 10.0)
    assert not p.set("TURN_RADIUS", float("nan"))
    assert p.get("TURN_RADIUS") == 300.0
    assert p.set("TURN_RADIUS", 400.0) and p.get("TURN_RADIUS") == 400.0
    with pytest.raises(ParamError):
        p.get("NO_SUCH_PARAM")


def test_values_persist_across_instances(tmp_path) -> None:
    path = tmp_path / "sub" / "params.json"
    p = Params(path=path)
    assert p.set("LOITER_RADIUS", 250.0)
    assert json.loads(path.read_text())["LOITER_RADIUS"] == 250.0
    assert Params(path=path).get("LOITER_RADIUS") == 250.0
    assert list(path.parent.iterdir()) == [path]  # no temp files left behind


def test_bad_entries_in_the_file_are_ignored_and_a_broken_file_is_an_error(tmp_path) -> None:
    path = tmp_path / "params.json"
    path.write_text(json.dumps({"TURN_RADIUS": 5.0, "UNKNOWN": 1, "WP_RADIUS": 40}))
    p = Params(path=path)
    assert p.get("TURN_RADIUS") == 300.0 and p.get("WP_RADIUS") == 40.0
    path.write_text("{not json")
    with pytest.raises(ParamError, match="cannot read"):
        Params(path=path)
