"""``vfc swarm``'s bad input: each error names the flag, file, line or value and exits 2 before any vehicle
starts (no socket bound, no log written)."""

from __future__ import annotations

import pytest

from vfc.app.cli import main


def _error(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    return capsys.readouterr().err


@pytest.mark.parametrize(("argv", "message"), [
    (["--auto-offset-line", "90"], "--auto-offset-line '90': expected BEARING,DIST (degrees, metres)"),
    (["--auto-offset-line", "east,5"], "--auto-offset-line 'east,5': BEARING and DIST must be numbers"),
    (["--count", "0"], "--count: 0 outside [1, 255]"),
    (["--vehicle", "1:airframe=brick"], "--vehicle '1:airframe=brick': unknown airframe 'brick'"),
    (["--vehicle", "1:colour=red"], "--vehicle '1:colour=red': 'colour=red' is not KEY=VALUE with KEY one of "
                                    "airframe, params, seed"),
    (["--vehicle", "x:seed=1"], "--vehicle 'x:seed=1': instance 'x' is not an integer"),
])
def test_bad_flags_are_named(capsys, argv, message):
    assert message in _error(capsys, ["swarm", *argv])


def test_a_missing_swarm_file_is_named(tmp_path, capsys):
    missing = tmp_path / "none.txt"
    assert main(["swarm", "--count", "2", "--swarm", str(missing), "--no-log"]) == 2
    assert f"--swarm {missing}: cannot read it" in capsys.readouterr().err


def test_an_override_for_an_instance_outside_the_swarm_is_named(tmp_path, capsys):
    assert main(["swarm", "--count", "2", "--vehicle", "5:seed=3", "--no-log"]) == 2
    assert "--vehicle: instance 5 is not one of this swarm's (0..1)" in capsys.readouterr().err


def test_vehicles_on_top_of_each_other_are_refused(capsys):
    assert main(["swarm", "--count", "2", "--auto-offset-line", "0,0", "--no-log"]) == 2
    assert "vehicles 0 and 1 (sysid 1 and 2) start 0.00 m apart" in capsys.readouterr().err
