"""Scenario TOML: built-ins load; bad input raises errors naming the key."""

from __future__ import annotations

import pytest

from firesight.errors import ConfigError
from firesight.uav.scenario import builtin_scenarios, load_scenario

GOOD = """
name = "t"
[field]
width = 10.0
height = 8.0
ground = "forest"
[[fires]]
x = 3.0
y = 4.0
"""


def write(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_builtin_scenarios_load():
    assert set(builtin_scenarios()) >= {"lab", "forest", "nofire"}
    lab = load_scenario("lab")
    assert (lab.field.width, lab.field.height) == (4.0, 4.0)
    assert lab.mission.spacing == 1.0 and lab.mission.n_views == 3
    assert lab.mission.hover_time == 6.0
    assert len(lab.fires) == 1 and lab.ground == "lab"
    assert (lab.camera.width, lab.camera.height, lab.camera.focal_mm) == (752, 582, 3.6)
    assert not load_scenario("nofire").fires and load_scenario("nofire").distractors
    assert load_scenario("forest").fires[0].smoke


def test_a_good_file_loads(tmp_path):
    sc = load_scenario(write(tmp_path, GOOD))
    assert sc.name == "t" and sc.ground == "forest" and sc.fires[0].x == 3.0
    assert sc.home_xy == (0.0, 0.0)


@pytest.mark.parametrize("text,key", [
    ("colour = 1\n" + GOOD, "colour"),
    (GOOD.replace("width = 10.0", "widht = 10.0"), "field.widht"),
    (GOOD + "sise = 2.0\n", "fires[0].sise"),
    (GOOD + "[mission]\naltitud = 3.0\n", "mission.altitud"),
    (GOOD + "[vehicle]\nmass = -1.0\n", "vehicle.mass"),
    (GOOD + "[camera]\nwidth = 10.5\n", "camera.width"),
    (GOOD + "[sim]\nphysics_hz = 100.0\n", "sim.physics_hz"),
    (GOOD + "[wind]\nspeed = -2.0\n", "wind.speed"),
    (GOOD.replace("x = 3.0", "x = 30.0"), "fires[0].x"),
    (GOOD.replace("y = 4.0", "y = -0.5"), "fires[0].y"),
    (GOOD + "size = -0.3\n", "fires[0].size"),
    (GOOD + "growth = -0.1\n", "fires[0].growth"),
    (GOOD + "[[distractors]]\nkind = \"roof\"\nx = 1.0\ny = 1.0\nsize = -3.0\n",
     "distractors[0].size"),
    (GOOD + "[[distractors]]\nkind = \"ufo\"\nx = 1.0\ny = 1.0\n", "distractors[0].kind"),
    (GOOD.replace('ground = "forest"', 'ground = "moon"'), "field.ground"),
    (GOOD.replace("height = 8.0", "height = -8.0"), "field.height"),
    (GOOD.replace("x = 3.0", 'x = "three"'), "fires[0].x"),
    ("[fields]\nwidth = 1.0\n", "fields"),
    (GOOD + "[mission]\nviews_required = 5\n", "mission.views_required"),
    # issue 16 item 6
    (GOOD + "[[distractors]]\nkind = \"roof\"\nx = 500.0\ny = 1.0\n", "distractors[0].x"),
    ("seed = -5\n" + GOOD, "seed"),
    (GOOD + "[vehicle]\nmass = 60.0\n", "vehicle.mass"),
    (GOOD + "[vehicle]\nKm = 4.0\n", "vehicle.Km"),
    (GOOD + "[control]\nmax_tilt = 3.0\n", "control.max_tilt"),
    (GOOD + "[mission]\nspacing = 5.0\n", "mission.spacing"),
    (GOOD + "[mission]\nmax_accel = 9.0\n", "mission.max_accel"),
    (GOOD + "[mission]\nwait_timeout = 0.0\n", "mission.wait_timeout"),
    ("home = [50.0, 0.0]\n" + GOOD, "home"),
    (GOOD + "[mission]\nrevisits = -1\n", "mission.revisits"),
    (GOOD + "[sim]\ndetect = \"sometimes\"\n", "sim.detect"),
])
def test_bad_scenarios_name_the_key(tmp_path, text, key):
    with pytest.raises(ConfigError) as exc:
        load_scenario(write(tmp_path, text))
    assert exc.value.key == key, str(exc.value)
    assert key in str(exc.value)


def test_unknown_name_and_bad_toml(tmp_path):
    with pytest.raises(ConfigError, match="neither a file nor a built-in"):
        load_scenario("atlantis")
    with pytest.raises(ConfigError, match="scenario"):
        load_scenario(write(tmp_path, "[field\nwidth = 1"))


@pytest.mark.parametrize("text,key", [
    ("seed = -5\n" + GOOD, "seed"),
    (GOOD + "[vehicle]\nmass = 60.0\n", "vehicle.mass"),
    (GOOD + "[control]\nmax_tilt = 3.0\n", "control.max_tilt"),
    (GOOD + "[mission]\nspacing = 5.0\n", "mission.spacing"),
])
def test_cli_bad_scenario_exit_status_2(tmp_path, capsys, text, key):
    """``firesight simulate`` on a bad scenario: one line naming the key, exit status 2."""
    from firesight.cli import main

    code = main(["simulate", "--scenario", str(write(tmp_path, text)), "--out",
                 str(tmp_path / "o"), "--no-render"])
    assert code == 2
    assert key in capsys.readouterr().err


def test_speed_options_are_off_in_the_thesis_lab_and_on_in_the_field_preset():
    """``sim.detect`` / ``sim.smoke`` change the frames: the thesis scenario ``lab`` keeps every
    frame and the exact plume; the ``field`` preset takes both speed options (docs/uav.md,
    "Speed, fourth pass")."""
    lab = load_scenario("lab")
    assert (lab.sim.detect, lab.sim.smoke) == ("every", "exact")
    field = load_scenario("field")
    assert (field.sim.detect, field.sim.smoke) == ("mission", "fast")
