"""Shipped scenarios by name: the catalog lists every packaged TOML with its description,
``find_scenario`` tells names from paths, and ``usm-qp run NAME`` / ``usm-qp scenarios``
work from any folder; a name that is neither exits 2 with one line naming the choices."""

from __future__ import annotations

import json
import tomllib
from importlib import metadata
from importlib.resources import files

import pytest

from usm_qp.cli import main
from usm_qp.errors import ConfigError, UsmQpError
from usm_qp.scenarios.catalog import find_scenario, shipped_scenarios


def _packaged() -> dict[str, str]:
    """name -> description, read straight from the package data (independent of paths.py)."""
    folder = files("usm_qp") / "data" / "tasks"
    return {entry.name[:-5]: tomllib.loads(entry.read_text()).get("description", "")
            for entry in folder.iterdir() if entry.name.endswith(".toml")}


def test_catalog_lists_every_packaged_scenario_with_its_description():
    packaged = _packaged()
    shipped = shipped_scenarios()
    assert [s.name for s in shipped] == sorted(packaged)
    assert {s.name: s.description for s in shipped} == packaged
    assert all(s.path.is_file() and s.path.stem == s.name for s in shipped)


def test_find_scenario_tells_names_from_paths(tmp_path, monkeypatch):
    assert find_scenario("drift").name == "drift.toml"
    own = tmp_path / "drift.toml"  # a file of the same name is a path, not the shipped one
    own.write_text("name = 'x'\nduration_s = 1.0\n")
    assert find_scenario(own) == own
    monkeypatch.chdir(tmp_path)
    assert find_scenario("./drift.toml").resolve() == own
    assert find_scenario("drift.toml").resolve() == own
    assert find_scenario("drift") != own  # a bare word: the shipped scenario
    bare = tmp_path / "mycase"
    bare.write_text("")
    assert find_scenario("mycase").resolve() == bare  # not shipped, but a file of that name


@pytest.mark.parametrize("given", ["no_such_thing", "tasks/no_such_thing.toml", "x/y.toml"])
def test_unknown_scenario_names_the_shipped_ones(given):
    with pytest.raises(ConfigError) as info:
        find_scenario(given)
    message = str(info.value)
    assert given in message and "\n" not in message
    assert all(name in message for name in _packaged())
    assert isinstance(info.value, UsmQpError)


def test_run_by_name_from_another_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # no tasks/ here: the name must come from package data
    assert main(["run", "drift", "--set", "duration_s=0.3", "--out", "out"]) == 0
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["scenario"] == "drift" and metrics["duration_s"] == pytest.approx(0.3)
    assert "wrote out/" in capsys.readouterr().out


def test_run_unknown_name_is_one_line_exit_2(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "ca_singel_tb"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("usm-qp: error: unknown scenario")
    assert "ca_single_tb" in err  # the list of shipped names
    assert not (tmp_path / "results").exists()


def test_scenarios_command_lists_names_and_descriptions(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    packaged = _packaged()
    assert len(lines) == len(packaged)
    for line, (name, description) in zip(lines, sorted(packaged.items()), strict=True):
        assert line.split()[0] == name and line.rstrip().endswith(description)


def test_version_flag(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"usm-qp {metadata.version('usm-qp')}"
