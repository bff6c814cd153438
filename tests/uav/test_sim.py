"""End-to-end: short scenarios flown with the real detector in the loop, and the CLI."""

from __future__ import annotations

import csv
import json

import cv2
import numpy as np
import pytest

from firesight.cli import main
from firesight.errors import MethodError
from firesight.types import Alarm
from firesight.uav.camera import Camera, Pose
from firesight.uav.scenario import load_scenario
from firesight.uav.scene import Distractor, Field, Fire, Scene
from firesight.uav.sim import Simulator

SMALL = """
name = "small"
duration = 70.0
seed = 2
home = [0.0, 0.0]
[field]
width = 2.0
height = 2.0
ground = "lab"
{objects}
[camera]
width = 376
height = 291
[sim]
px_per_m = 150.0
[mission]
altitude = 1.5
speed = 0.3
spacing = 1.0
hover_time = 2.0
settle_time = 0.5
observe_time = 1.0
resume_after_observe = false
gate = 0.4
reject_radius = 0.4
"""
FIRE = "[[fires]]\nx = 1.2\ny = 1.1\nsize = 0.3\n"
TARP = "[[distractors]]\nkind = \"tarp\"\nx = 1.2\ny = 1.1\nsize = 0.3\n"


def scenario_file(tmp_path, objects):
    p = tmp_path / "small.toml"
    p.write_text(SMALL.format(objects=objects))
    return p


def test_short_fire_mission_detects_confirms_and_geolocates(tmp_path):
    got: list[Alarm] = []
    sc = load_scenario(scenario_file(tmp_path, FIRE))
    res = Simulator(sc, alarm_sinks=[got.append]).run()
    s = res.summary
    assert s["alarms"] == 1 and s["false_alarms"] == 0, s
    assert s["time_to_first_detection_s"] <= s["time_to_first_candidate_s"] \
        < s["time_to_confirmation_s"]
    assert s["geolocation_error_m"][0] < 0.2
    assert s["hover_rms_m"] < 0.1
    assert s["final_state"] == "done"
    assert len(got) == 1 and len(got[0].evidence) == 3
    kinds = [r["type"] for r in res.records]
    assert kinds.index("candidate") < kinds.index("alarm")
    dets = [r for r in res.records if r["type"] == "detection"]
    assert dets and all("position" in d for r in dets for d in r["detections"])


def test_evidence_is_drawn_only_for_the_kept_frames_and_equals_the_eager_drawing(tmp_path):
    # without a frame sink the hover frames' annotated views are deferred: drawn only for the
    # frames an alarm keeps, with the status line of their own frame (not of the alarm's)
    sc = load_scenario(scenario_file(tmp_path, FIRE))
    lazy, eager = Simulator(sc), Simulator(sc, frame_sinks=[lambda *a: None])
    calls = []
    draw = lazy._overlay
    lazy._overlay = lambda *a: calls.append(1) or draw(*a)  # type: ignore[method-assign]
    a, b = lazy.run(), eager.run()
    assert len(a.alarms) == len(b.alarms) == 1
    ev_a, ev_b = a.alarms[0].evidence, b.alarms[0].evidence
    assert len(ev_a) == len(ev_b) == 3 and len(calls) == 3
    for x, y in zip(ev_a, ev_b, strict=True):
        assert isinstance(x, np.ndarray) and np.array_equal(x, y)


def test_static_distractor_is_rejected_and_raises_no_alarm(tmp_path):
    # The colour layer alone makes the static tarp a candidate; the confirmation hovers reject it.
    sc = load_scenario(scenario_file(tmp_path, TARP))
    res = Simulator(sc, method="colour").run()
    assert res.summary["alarms"] == 0
    assert res.summary["rejected_candidates"] >= 1
    assert res.summary["final_state"] == "done"


def test_static_distractor_raises_no_alarm_with_the_motion_layer(tmp_path):
    # With the default two-layer detector the static tarp does not move like fire at all.
    sc = load_scenario(scenario_file(tmp_path, TARP))
    res = Simulator(sc).run()
    assert res.summary["alarms"] == 0
    assert res.summary["final_state"] == "done"


def test_no_render_run_is_fast_and_follows_the_path(tmp_path):
    sc = load_scenario(scenario_file(tmp_path, FIRE))
    res = Simulator(sc, render=False).run()
    s = res.summary
    assert s["frames"] == 0 and s["alarms"] == 0 and s["final_state"] == "done"
    assert s["search_tracking_rms_m"] < 0.05
    # the path's corners were visited
    xy = res.log[:, 1:3]
    for w in res.path_waypoints:
        assert np.min(np.hypot(*(xy - w[:2]).T)) < 0.05


def test_unknown_method_is_a_method_error(tmp_path):
    sc = load_scenario(scenario_file(tmp_path, FIRE))
    with pytest.raises(MethodError):
        Simulator(sc, method="no-such-method")


def test_simulate_cli_writes_every_output(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", "--scenario", str(scenario_file(tmp_path, FIRE)), "--out",
                 str(out)]) == 0
    text = capsys.readouterr().out
    assert "geolocation error" in text and "trajectory:" in text
    for name in ("trajectory.csv", "mission.jsonl", "summary.json", "onboard.mp4",
                 "trajectory_3d.png", "trajectory_x.png", "trajectory_y.png"):
        assert (out / name).stat().st_size > 0, name
    rows = list(csv.DictReader(open(out / "trajectory.csv")))
    assert {"t", "x", "x_ref", "state"} <= set(rows[0]) and rows[-1]["state"] == "done"
    recs = [json.loads(x) for x in (out / "mission.jsonl").read_text().splitlines()]
    alarm = [r for r in recs if r["type"] == "alarm"]
    assert len(alarm) == 1 and len(alarm[0]["position"]) == 2
    assert recs[-1]["type"] == "summary"
    assert list((out / "alarms").glob("*_view*.png"))
    import cv2

    cap = cv2.VideoCapture(str(out / "onboard.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == recs[-1]["frames"]


def test_simulate_cli_no_render_and_bad_scenario(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["simulate", "--scenario", "lab", "--out", str(out), "--no-render",
                 "--no-plots", "--duration", "5"]) == 0
    assert (out / "trajectory.csv").exists() and not (out / "onboard.mp4").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL.format(objects="[[fires]]\nx = 9.0\ny = 1.0\n"))
    assert main(["simulate", "--scenario", str(bad), "--out", str(out)]) == 2
    assert "fires[0].x" in capsys.readouterr().err


def test_rendered_fire_lands_where_the_camera_model_projects_it():
    scene = Scene(Field(0, 0, 4, 4), (Fire(2.0, 2.0, size=0.3),), ground="lab", noise=0.0,
                  px_per_m=150)
    cam = Camera()
    pose = Pose(1.8, 2.1, 1.5, 0.02, -0.03, 0.4)
    img, ir = scene.render(cam, pose, 1.0, ir=True)
    fire = (img[..., 0] > 200) & (img[..., 2] < 150)  # flame colours on a grey floor
    ys, xs = np.nonzero(fire)
    uv, _ = cam.project(pose, [[2.0, 2.0, 0.0]])
    # the flame wanders by up to 8 % of its size (2.4 cm ≈ 9 px here) plus jitter
    assert abs(xs.mean() - uv[0, 0]) < 20 and abs(ys.mean() - uv[0, 1]) < 20
    assert ir is not None and ir[fire].mean() > 200 and np.median(ir) < 120
    # no fire before it starts
    scene2 = Scene(Field(0, 0, 4, 4), (Fire(2.0, 2.0, start=5.0),), ground="lab", noise=0.0,
                   px_per_m=150)
    img2, _ = scene2.render(cam, pose, 1.0)
    assert not ((img2[..., 0] > 200) & (img2[..., 2] < 150)).any()


def test_grey_ground_is_warped_on_one_channel_with_the_same_pixels():
    # the lab floor is grey: its view is the 1-channel warp replicated, pixel for pixel the
    # 3-channel warp (poses with roll, pitch, yaw and the field's edge in view)
    f = Field(0, 0, 4, 4)
    scene = Scene(f, (Fire(2.0, 2.0, size=0.3),), ground="lab", seed=3, px_per_m=150)
    three = Scene(f, (Fire(2.0, 2.0, size=0.3),), ground="lab", seed=3, px_per_m=150)
    three._grey = None  # the same scene on the 3-channel path
    assert scene._grey is not None
    cam = Camera()
    rng = np.random.default_rng(0)
    for _ in range(6):
        pose = Pose(*rng.uniform(-0.5, 4.5, 2), rng.uniform(0.5, 3.0), *rng.uniform(-0.2, 0.2, 2),
                    rng.uniform(-3, 3))
        want = cam.render(scene.rgb, scene.affine, pose, border=(0, 0, 0))
        got = cv2.cvtColor(cam.render(scene._grey, scene.affine, pose, border=0),
                           cv2.COLOR_GRAY2RGB)
        assert np.array_equal(got, want)
        assert np.array_equal(scene.render(cam, pose, 1.0)[0], three.render(cam, pose, 1.0)[0])
    # a forest (or any coloured) raster keeps the 3-channel path
    assert Scene(Field(0, 0, 20, 20), ground="forest", px_per_m=10)._grey is None


def test_culling_unseen_patches_changes_no_frame():
    # the view flies over and away from a smoking disc fire and a spreading fire: with the
    # unseen patches skipped (their random draws made all the same) every RGB and IR frame is
    # the one rendered with every patch computed
    from firesight.uav.spread import Spread

    fires = (Fire(8.0, 8.0, size=1.0, smoke=True),
             Fire(30.0, 30.0, spread=Spread(0.05, 0.01, 2.0, 30.0, s0=20.0)))
    f = Field(0, 0, 40, 40)
    culled = Scene(f, fires, ground="forest", seed=2, px_per_m=8, wind=(1.0, 0.5))
    full = Scene(f, fires, ground="forest", seed=2, px_per_m=8, wind=(1.0, 0.5))
    full.cull = False
    cam = Camera()
    skipped = 0
    for k in range(40):
        x = 40.0 * k / 39
        pose = Pose(x, x, 10.0, 0.0, 0.0, 0.3)
        (a, ia), (b, ib) = culled.render(cam, pose, 2.0 + 0.5 * k, ir=True), \
            full.render(cam, pose, 2.0 + 0.5 * k, ir=True)
        assert np.array_equal(a, b) and np.array_equal(ia, ib), k
        fp = cam.project(pose, np.array([[8.0, 8.0, 0.0], [30.0, 30.0, 0.0]]))[0]
        skipped += int(not ((0 <= fp[:, 0]) & (fp[:, 0] < 752) & (0 <= fp[:, 1])
                            & (fp[:, 1] < 582)).all())
    assert skipped > 10  # frames with a fire out of view were rendered (and compared)


def _blend_reference(camera, pose, img, ir, patch, cx, cy, half, hot):
    """Scene._blend in its first form (the broadcast expression)."""
    from firesight.uav.scene import _view_box

    box = _view_box(camera, pose, img.shape, cx, cy, half, patch.shape[0])
    if box is None:
        return
    hmat, (x0, y0, x1, y1) = box
    shift = np.array([[1.0, 0, -x0], [0, 1.0, -y0], [0, 0, 1.0]])
    warped = cv2.warpPerspective(patch, shift @ hmat, (x1 - x0, y1 - y0),
                                 flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                                 borderValue=(0, 0, 0, 0))
    a = warped[..., 3:4] * (1.0 / 255.0)
    roi = img[y0:y1, x0:x1].astype(np.float32)
    img[y0:y1, x0:x1] = (roi * (1 - a) + warped[..., :3] * a).astype(np.uint8)
    if ir is not None and isinstance(hot, np.ndarray):
        a = cv2.warpPerspective(hot, shift @ hmat, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_CONSTANT, borderValue=0)[..., None]
        hot = True
    if ir is not None and hot:
        r = ir[y0:y1, x0:x1].astype(np.float32)
        ir[y0:y1, x0:x1] = (r * (1 - a[..., 0]) + 255.0 * a[..., 0]).astype(np.uint8)


def test_blend_equals_the_broadcast_expression():
    # fire, smoke and spreading-fire patches blended into views that hold them whole or cut
    from firesight.uav.spread import Spread

    fires = (Fire(8.0, 8.0, size=1.5, smoke=True),
             Fire(30.0, 30.0, spread=Spread(0.05, 0.01, 2.0, 30.0, s0=40.0)))
    scene = Scene(Field(0, 0, 40, 40), fires, ground="forest", seed=2, px_per_m=8,
                  wind=(1.0, 0.5))
    cam = Camera()
    rng = np.random.default_rng(5)
    for x, y, z in ((8.0, 8.0, 12.0), (11.0, 9.0, 8.0), (30.0, 31.0, 15.0), (27.0, 30.0, 6.0)):
        pose = Pose(x, y, z, 0.05, -0.03, 0.4)
        base = rng.integers(0, 256, (582, 752, 3), dtype=np.uint8)
        ir0 = rng.integers(0, 256, (582, 752), dtype=np.uint8)
        patches = [(*scene._fire_patch(0, 5.0, 140), True),
                   (*scene._smoke_patch(0, 5.0), False)]
        sp = scene._spread_patch(1, 60.0, 128)
        patches.append((sp[0], sp[2], sp[3], sp[4], sp[1]))
        for patch, cx, cy, half, hot in patches:
            a, ia, b, ib = base.copy(), ir0.copy(), base.copy(), ir0.copy()
            scene._blend(cam, pose, a, ia, patch, cx, cy, half, hot=hot)
            _blend_reference(cam, pose, b, ib, patch, cx, cy, half, hot)
            assert np.array_equal(a, b) and np.array_equal(ia, ib)


def test_scene_is_deterministic_and_distractors_are_warm_in_ir():
    f = Field(0, 0, 60, 60)
    d = (Distractor("roof", 30, 30, 10, 15),)
    a = Scene(f, (), d, ground="forest", seed=4, px_per_m=10)
    b = Scene(f, (), d, ground="forest", seed=4, px_per_m=10)
    assert np.array_equal(a.rgb, b.rgb)
    cam = Camera()
    img, ir = a.render(cam, Pose(30, 30, 20), 0.0, ir=True)
    c = ir[ir.shape[0] // 2, ir.shape[1] // 2]
    assert c > 130 and np.median(ir) < 100
    assert img[img.shape[0] // 2, img.shape[1] // 2, 0] > 140  # red roof below the vehicle


def test_any_registered_method_drives_the_loop(tmp_path):
    """``--method visible`` works the same way once that method is registered."""
    import dataclasses

    from firesight.methods.colour import ColourDetector
    from firesight.methods.registry import register_method

    seen = []

    class Spy(ColourDetector):
        def process(self, frame):
            seen.append(frame)
            return super().process(frame)

    register_method("uav-test-spy", Spy)
    sc = dataclasses.replace(load_scenario(scenario_file(tmp_path, FIRE)), duration=2.0)
    res = Simulator(sc, method="uav-test-spy").run()
    assert res.summary["method"] == "uav-test-spy"
    assert len(seen) == res.summary["frames"] == 26  # 2 s at 12.5 fps, from the first step
    assert all(isinstance(f.pose, Pose) and f.image.shape == (291, 376, 3) for f in seen)
    assert [f.index for f in seen] == list(range(26))


def test_detect_mission_renders_and_detects_only_where_the_mission_reads_frames(tmp_path):
    """``sim.detect = "mission"``: frames of take-off, transit, approach and return are
    neither rendered nor detected, the detector is reset when detection resumes, the fire is
    still confirmed; with a frame sink (the video) every frame is processed."""
    import dataclasses

    from firesight.uav.mission import State
    from firesight.uav.sim import _PERCEIVE

    base = load_scenario(scenario_file(tmp_path, FIRE))
    sc = dataclasses.replace(base, sim=dataclasses.replace(base.sim, detect="mission"))
    sim = Simulator(sc)
    phases: list[State] = []
    resets = []
    process, reset = sim.detector.process, sim.detector.reset
    sim.detector.process = lambda f: (phases.append(sim.mission.phase), process(f))[1]
    sim.detector.reset = lambda: (resets.append(sim.mission.phase), reset())[1]
    renders = []
    render = sim.scene.render
    sim.scene.render = lambda *a, **k: (renders.append(1), render(*a, **k))[1]
    s = sim.run().summary
    assert s["alarms"] == 1 and s["false_alarms"] == 0 and s["fires_missed"] == 0, s
    assert s["detect"] == "mission" and s["frames_skipped"] > 0
    assert len(phases) == len(renders) == s["frames"] - s["frames_skipped"]
    assert set(phases) <= set(_PERCEIVE) and State.HOVER in phases
    assert resets and set(resets) <= set(_PERCEIVE)  # resumed after take-off / the approach
    every = Simulator(base).run().summary
    assert s["frames"] == pytest.approx(every["frames"], abs=30)  # camera frames, all counted
    assert "frames_skipped" not in every
    # with a frame sink nothing is skipped
    n: list[int] = []
    sunk = Simulator(dataclasses.replace(sc, duration=3.0),
                     frame_sinks=[lambda *a: n.append(1)]).run().summary
    assert sunk["frames_skipped"] == 0 and len(n) == sunk["frames"] > 0


def _smoke_reference(scene, k, t, n=96):
    """Scene._smoke_patch in its first form (the whole-grid meshgrid expression)."""
    plume = scene._plume(k, t, n, None)
    if plume is None:
        return None
    px, py, rad, op, cx, cy, half = plume
    g = (np.arange(n, dtype=np.float32) + 0.5) / n * 2 - 1
    gx, gy = np.meshgrid(g * half + cx, -g * half + cy)
    a = np.zeros((n, n), np.float32)
    for x, y, r, o in zip(px, py, rad, op, strict=True):
        a = a + o * np.exp(-((gx - x) ** 2 + (gy - y) ** 2) / (2 * r * r))
    a = 1.0 - np.exp(-a)
    rgb = np.empty((n, n, 3), np.float32)
    rgb[...] = (185.0, 185.0, 190.0)
    return np.concatenate([rgb, a[..., None] * 255.0], axis=-1), cx, cy, half


def test_smoke_patch_equals_the_meshgrid_expression():
    # per-row / per-column squared offsets and in-place steps: the same float64 patch, bit
    # for bit, from the first puff to the full 8-s plume, with and without wind
    for wind in ((0.0, 0.0), (3.0, 5.2), (-6.0, 1.0)):
        scene = Scene(Field(0, 0, 40, 40), (Fire(8.0, 8.0, size=1.5, growth=0.01, smoke=True),),
                      ground="forest", seed=2, px_per_m=8, wind=wind)
        for t in (0.0, 0.3, 2.7, 8.0, 31.4):
            for n in (96, 37):
                got, ref = scene._smoke_patch(0, t, n), _smoke_reference(scene, 0, t, n)
                assert got[1:] == ref[1:]
                assert got[0].dtype == ref[0].dtype == np.float64
                assert got[0].tobytes() == ref[0].tobytes(), (wind, t, n)


def test_fast_smoke_changes_frames_by_at_most_one_grey_level_and_only_under_the_plume():
    """``sim.smoke = "fast"``: the plume's opacity in float32 over its constant colour
    (``cv2.blendLinear``, rounded): within one grey level of the exact plume, identical
    outside the plume's square and without smoke; a bad value is a ConfigError naming
    ``sim.smoke``."""
    from firesight.errors import ConfigError
    from firesight.uav.scene import _view_box

    fires = (Fire(20.0, 20.0, size=2.0, smoke=True),)
    kw = dict(ground="forest", seed=3, px_per_m=10, wind=(4.0, 2.0))
    exact = Scene(Field(0, 0, 40, 40), fires, **kw)
    fast = Scene(Field(0, 0, 40, 40), fires, smoke="fast", **kw)
    bare = Scene(Field(0, 0, 40, 40), (Fire(20.0, 20.0, size=2.0),), smoke="fast", **kw)
    bare_exact = Scene(Field(0, 0, 40, 40), (Fire(20.0, 20.0, size=2.0),), **kw)
    cam = Camera()
    changed = 0
    for k, (x, y, z) in enumerate(((20.0, 20.0, 25.0), (28.0, 22.0, 15.0), (12.0, 14.0, 30.0),
                                   (38.0, 38.0, 8.0))):
        pose = Pose(x, y, z, 0.03, -0.02, 0.5 * k)
        t = 3.0 + 2.5 * k
        a, b = exact.render(cam, pose, t)[0], fast.render(cam, pose, t)[0]
        d = np.abs(a.astype(int) - b.astype(int))
        assert d.max() <= 1
        _, _, _, _, cx, cy, half = exact._plume(0, t, 96, None)
        box = _view_box(cam, pose, a.shape, cx, cy, half, 96)
        outside = np.ones(a.shape[:2], bool)
        if box is not None:
            x0, y0, x1, y1 = box[1]
            outside[y0:y1, x0:x1] = False
            changed += int((d > 0).any())
        assert not d[outside].any()
        no_plume = bare_exact.render(cam, pose, t)[0]
        assert np.array_equal(bare.render(cam, pose, t)[0], no_plume)
        if box is not None:
            assert (b != no_plume).any()  # the fast plume is drawn
    assert changed >= 2
    with pytest.raises(ConfigError, match="sim.smoke"):
        Scene(Field(0, 0, 4, 4), smoke="float16")


def test_smoke_option_in_scenario_files_and_summary(tmp_path):
    from firesight.errors import ConfigError

    p = tmp_path / "s.toml"
    p.write_text(SMALL.format(objects=FIRE).replace("duration = 70.0", "duration = 3.0")
                 .replace("[sim]\n", "[sim]\nsmoke = \"fast\"\n"))
    sc = load_scenario(p)
    assert sc.sim.smoke == "fast"
    assert Simulator(sc).scene.smoke == "fast"
    assert Simulator(sc).run().summary["smoke"] == "fast"
    assert load_scenario(scenario_file(tmp_path, FIRE)).sim.smoke == "exact"  # the default
    p.write_text(p.read_text().replace('smoke = "fast"', 'smoke = "float32"'))
    with pytest.raises(ConfigError, match="sim.smoke"):
        load_scenario(p)


def test_simulate_cli_fast_applies_the_speed_options_to_any_scenario(tmp_path):
    """``--fast`` = sim.detect = mission + sim.smoke = fast on a scenario file without them."""
    out = tmp_path / "fast"
    assert main(["simulate", "--scenario", str(scenario_file(tmp_path, FIRE)), "--out",
                 str(out), "--fast", "--no-video", "--no-plots"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["detect"] == "mission" and s["smoke"] == "fast"
    assert s["frames_skipped"] > 0  # take-off and transit frames were not rendered
    assert s["alarms"] == 1 and s["final_state"] == "done"  # the same mission outcome
