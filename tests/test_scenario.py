"""Scenario files: validation with one-line errors naming file, section and key; paths
relative to the file; command-line overrides; the shipped examples."""

from pathlib import Path

import pytest

from gridcov.coverage import START_MODES
from gridcov.scenario import Scenario, ScenarioError, check_value, load_scenario

from conftest import ROOT

EXAMPLES = ROOT / "examples"


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_defaults_for_a_bare_map():
    s = Scenario.for_map(ROOT / "maps" / "office.yaml")
    assert (s.robots.count, s.robots.start, s.robots.seed) == (16, "random", 0)
    assert (s.motion.method, s.motion.centroid, s.motion.max_speed, s.motion.dt) == ("anyangle", "projected", 1.0, 1.0)
    assert (s.motion.iterations, s.motion.tol, s.motion.patience) == (300, None, 3)   # tol None: 0.2 of a cell
    assert s.density.kind == "uniform" and s.sensing is None
    assert s.map.largest_component is True and s.map.unknown == "obstacle"
    assert s.output.animation and s.output.mp4 and s.output.snapshots == ()


@pytest.mark.parametrize("name", ["paper_experiment", "narrow_passage", "willow_hotspots"])
def test_examples_load_and_round_trip(name):
    s = load_scenario(EXAMPLES / f"{name}.toml")
    assert s.map.path.is_absolute() and s.map.path.exists()
    assert s.output.dir == (ROOT / "runs" / name).resolve()
    assert Scenario.from_dict(s.to_dict()) == s


def test_paper_example_is_the_papers_experiment():
    s = load_scenario(EXAMPLES / "paper_experiment.toml")
    assert s.map.path == (ROOT / "maps" / "paper_square.yaml").resolve()
    assert (s.robots.count, s.robots.start, s.motion.max_speed, s.motion.dt, s.motion.method) == \
        (20, "corner", 1.0, 1.0, "anyangle")
    assert s.output.snapshots == (3.0, 6.0, 15.0, 30.0)


def test_paths_are_relative_to_the_file_not_the_current_folder(tmp_path, monkeypatch):
    sub = tmp_path / "scen"
    sub.mkdir()
    path = write(sub, '[map]\npath = "../maps/x.yaml"\n[density]\nkind = "image"\nimage = "d.png"\n'
                      '[output]\ndir = "out"\n')
    monkeypatch.chdir(ROOT)
    s = load_scenario(path)
    assert s.map.path == (tmp_path / "maps" / "x.yaml").resolve()
    assert s.density.image == (sub / "d.png").resolve()
    assert s.output.dir == (sub / "out").resolve()
    assert s.name == "s"          # the file's stem when the file has no name


def test_gaussian_and_sensing_sections(tmp_path):
    s = load_scenario(write(tmp_path, '[map]\npath = "m.yaml"\n[density]\nkind = "gaussian"\n'
                                      'means = [[1, 2], [3, 4.5]]\nsigma = [1, 2]\nweights = [1, 3]\n'
                                      '[sensing]\nradius = 2\n[motion]\nmax_speed = "unlimited"\n'
                                      '[robots]\nstart = [[1, 1], [2, 2], [3, 3]]\n'))
    assert s.density.means == ((1.0, 2.0), (3.0, 4.5)) and s.density.sigma == (1.0, 2.0)
    assert s.sensing.radius == 2.0 and s.sensing.falloff == "exponential"
    assert s.motion.max_speed is None
    assert s.robots.count == 3 and s.robots.start == ((1.0, 1.0), (2.0, 2.0), (3.0, 3.0))
    assert Scenario.from_dict(s.to_dict()) == s
    assert s.to_dict()["motion"]["max_speed"] == "unlimited"


@pytest.mark.parametrize("body, message", [
    ('[map]\npath = "m.yaml"\n[motion]\nmax_speed = "fast"\n',
     '[motion] max_speed: expected a number > 0 or "unlimited", got \'fast\''),
    ('[map]\npath = "m.yaml"\n[motion]\nspeed = 1\n',
     "[motion] unknown key 'speed'; expected one of method, centroid, max_speed, dt, iterations, tol, patience, feedforward, objective"),
    ('[map]\npath = "m.yaml"\n[robot]\ncount = 1\n',
     "unknown key 'robot'; expected some of density, deploy, description, map, motion, name, output, robots, sensing"),
    ('[map]\npath = "m.yaml"\n[robots]\ncount = true\n', "[robots] count: expected an integer >= 1, got True"),
    ('[map]\npath = "m.yaml"\n[robots]\ncount = 2.5\n', "[robots] count: expected an integer >= 1, got 2.5"),
    ('[map]\npath = "m.yaml"\n[robots]\nstart = "middle"\n',
     "[robots] start: expected one of " + ", ".join(f'"{m}"' for m in START_MODES)
     + " or a list of [x, y] pairs (metres), got 'middle'"),
    ('[map]\npath = "m.yaml"\n[robots]\ncount = 3\nstart = [[1, 1]]\n',
     "[robots] count: 3 robots but start lists 1 positions"),
    ('[map]\npath = "m.yaml"\n[motion]\ndt = 0\n', "[motion] dt: expected a number > 0, got 0"),
    ('[map]\npath = "m.yaml"\n[motion]\nmethod = "astar"\n',
     '[motion] method: expected one of "dijkstra", "fmm", "anyangle", got \'astar\''),
    ('[map]\npath = 3\n', "[map] path: expected a file path (a string), got 3"),
    ('[map]\nresolution = 0.1\n', "[map] path: missing; a scenario needs the map to cover"),
    ('name = "x"\n', "[map] path: missing; a scenario needs the map to cover"),
    ('[map]\npath = "m.yaml"\n[density]\nkind = "gaussian"\nsigma = 1\n',
     '[density] means: missing; kind = "gaussian" needs the means [[x, y], ...] in metres'),
    ('[map]\npath = "m.yaml"\n[density]\nkind = "gaussian"\nmeans = [[1, 1]]\n',
     '[density] sigma: give exactly one of sigma (metres) or cov (m^2) for kind = "gaussian"'),
    ('[map]\npath = "m.yaml"\n[density]\nkind = "gaussian"\nmeans = [[1, 1], [2, 2]]\nsigma = [1, 2, 3]\n',
     "[density] sigma: expected one value per mean (2), got 3"),
    ('[map]\npath = "m.yaml"\n[density]\nsigma = 1\n', '[density] sigma: not used with kind = "uniform"'),
    ('[map]\npath = "m.yaml"\n[density]\nkind = "image"\n',
     '[density] image: missing; kind = "image" needs an image file'),
    ('[map]\npath = "m.yaml"\n[sensing]\nfalloff = "linear"\n',
     "[sensing] radius: missing; the sensing model needs a radius in metres"),
    ('[map]\npath = "m.yaml"\n[output]\nsnapshots = [1.5]\n',
     "[output] snapshots: 1.5 s is not a whole number of steps of dt = 1 s"),
    ('[map]\npath = "m.yaml"\n[output]\nsnapshots = 3\n',
     "[output] snapshots: expected a list of times >= 0 in seconds, got 3"),
    ('motion = 3\n[map]\npath = "m.yaml"\n', "[motion]: expected a table of keys, got 3"),
])
def test_bad_files_give_one_line_naming_the_key(tmp_path, body, message):
    path = write(tmp_path, body)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: {message}"
    assert "\n" not in str(info.value)


def test_not_toml_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match=r"s\.toml: not valid TOML: .*line 1"):
        load_scenario(write(tmp_path, "[map\npath = 1\n"))
    with pytest.raises(ScenarioError, match=r"nope\.toml: no such scenario file"):
        load_scenario(tmp_path / "nope.toml")


def test_overrides_replace_keys_and_are_checked():
    s = load_scenario(EXAMPLES / "willow_hotspots.toml")
    t = s.with_overrides({"robots.count": 5, "motion.max_speed": 2.0, "motion.dt": None})
    assert (t.robots.count, t.motion.max_speed, t.motion.dt) == (5, 2.0, s.motion.dt)
    assert t.density == s.density and t.map == s.map and t.name == s.name
    u = s.with_overrides({"density": {"kind": "uniform"}})       # a whole section
    assert u.density.kind == "uniform" and u.density.means is None
    with pytest.raises(ScenarioError, match=r"^command line: \[motion\] dt: expected a number > 0, got -1$"):
        s.with_overrides({"motion.dt": -1})
    assert s.robots.count == 24        # scenarios are immutable


def test_computation_leaves_out_outputs_and_names():
    s = load_scenario(EXAMPLES / "paper_experiment.toml")
    t = s.with_overrides({"output.snapshots": [1, 2], "name": "other"})
    assert t.computation() == s.computation()
    assert s.with_overrides({"robots.seed": 1}).computation() != s.computation()


def test_check_value_for_options():
    assert check_value("motion", "max_speed", "unlimited") is None
    assert check_value("robots", "count", 4) == 4
    with pytest.raises(ValueError, match="^expected an integer >= 1, got 0$"):
        check_value("robots", "count", 0)
    assert Path(check_value("map", "path", "a.yaml")) == Path("a.yaml")
