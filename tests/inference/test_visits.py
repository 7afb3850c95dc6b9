"""Passing an area is not visiting it: the standing test, the human-like operator, long and
diagonal routes, one set of names across demonstrations (issue 17)."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from inspectlang.inference.build import infer
from inspectlang.inference.corpus import diagonal_share, farthest_area, random_route
from inspectlang.inference.segment import SegmentConfig, label_runs, standing, visited_runs
from inspectlang.sim.rig import Rig

from .conftest import SMALL

CONFIG = SegmentConfig()
OWN_RIGS = Path(__file__).resolve().parents[2] / "benchmarks" / "rigs"  # held-out for inference


def drive_past(stop_at: float, stop_for: float, offset: float, speed: float = 0.8):
    """A straight drive along y = offset from x = 0 to x = 20, standing ``stop_for`` s at x =
    ``stop_at``; returns t, pose, velocity (10 Hz)."""
    xs, vs = [], []
    x = 0.0
    while x < 20.0:
        if stop_for > 0 and abs(x - stop_at) < speed * 0.05:
            xs += [x] * int(round(stop_for * 10))
            vs += [0.0] * int(round(stop_for * 10))
            stop_for = 0.0
        xs.append(x)
        vs.append(speed)
        x += speed * 0.1
    t = np.arange(len(xs)) * 0.1
    pose = np.c_[xs, np.full(len(xs), offset), np.zeros(len(xs))]
    return t, pose, np.c_[vs, np.zeros(len(xs))]


def visit(stop_for: float, offset: float, goal=(10.0, 0.0), start: float = 0.0) -> bool:
    t, pose, velocity = drive_past(10.0, stop_for, offset)
    pose[:, 0] += start
    still = standing(t, pose, velocity, CONFIG)
    peak = int(np.argmin(np.abs(pose[:, 0] - goal[0])))
    peaks = np.array([5, peak, len(t) - 5])
    (_, hit, _) = visited_runs(peaks, ["a", "g", "b"], {"g": goal}, t, pose[:, :2], still, CONFIG)
    return hit


def test_driving_past_is_not_a_visit_and_stopping_is():
    assert not visit(0.0, 0.0)  # straight through the goal, never standing
    assert not visit(0.3, 0.0)  # a hesitation on the way
    assert visit(1.0, 0.0)  # a short inspection
    assert visit(10.0, 0.5)  # a long one a little off the centre
    assert not visit(5.0, 1.8)  # standing, but beside the goal, not at it


@settings(max_examples=60, deadline=None)
@given(stop_for=st.floats(0.0, 10.0), offset=st.floats(0.0, 2.5))
def test_a_visit_is_standing_long_enough_close_enough(stop_for, offset):
    """The rule, for any stop: a visit exactly when the robot stood at least ``min_dwell`` s
    within ``dwell_radius`` of the goal (stops are whole steps, so compare rounded)."""
    steps = int(round(stop_for * 10))
    expected = steps * 0.1 >= CONFIG.min_dwell - 1e-9 and offset <= CONFIG.dwell_radius
    assert visit(stop_for, offset) == expected


def test_turning_on_the_spot_is_not_standing():
    t = np.arange(40) * 0.1
    pose = np.c_[np.full(40, 3.0), np.full(40, 3.0), np.linspace(0, np.pi / 2, 40)]
    assert not standing(t, pose, np.zeros((40, 2)), CONFIG).any()
    pose[:, 2] = 0.0
    assert standing(t, pose, np.zeros((40, 2)), CONFIG).all()


def test_where_the_recording_starts_is_a_visit():
    t, pose, velocity = drive_past(10.0, 0.0, 0.0)
    still = standing(t, pose, velocity, CONFIG)
    (hit, _) = visited_runs(np.array([3, 100]), ["s", "b"], {"s": (0.0, 0.0)}, t, pose[:, :2],
                            still, CONFIG)
    assert hit


def test_label_runs():
    assert label_runs(["a", "a", "b", "a"]) == [(0, 1), (2, 2), (3, 3)]
    assert label_runs([]) == []


def test_the_baseline_keeps_every_pass():
    t, pose, velocity = drive_past(10.0, 0.0, 0.0)
    still = standing(t, pose, velocity, CONFIG)
    off = SegmentConfig(min_dwell=0.0)
    assert visited_runs(np.array([5, 125, 240]), ["a", "g", "b"], {"g": (10.0, 0.0)}, t,
                        pose[:, :2], still, off) == [False, True, False]


# ---- routes ---------------------------------------------------------------------------------

@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), length=st.integers(1, 14), share=st.floats(0.0, 1.0))
def test_random_routes_hold_the_diagonal_share_asked_for(seed, length, share):
    areas = Rig.load("default").areas
    route = random_route(areas, np.random.default_rng(seed), length, "1", share)
    assert len(route) == length
    assert all(a != b for a, b in zip(["1"] + route, route))
    assert diagonal_share(areas, route, "1") >= np.ceil(share * length - 1e-9) / length - 1e-9


def test_opposite_corners():
    areas = Rig.load("default").areas
    assert [farthest_area(areas, a) for a in "1234"] == ["3", "4", "1", "2"]


# ---- scripted and human-like demonstrations -----------------------------------------------

@pytest.mark.parametrize("rig, route, seed", [
    ("default", "1 3 1 3", 0),  # the case: corner 4 passed on every leg
    ("default", "1 4 3 1 3", 1),  # corner 4 visited once, passed twice
    ("heldout_crossing", "1 3 4 2 1", 0),
    ("hard_keepleft_outer", "3 1 2 1 3 2 4 2 3", 1),  # the stop came after the run's peaks
    ("hard_weave", "2 4 2 4 2 4 2 4 2 1 2 4", 0),  # a hesitation beside corner 3, outside it
    ("hard_clutter", "3 2 4 2 4", 0),  # the start area, dim in the saliency map, still opens it
    (str(OWN_RIGS / "open_deck.toml"), "3 2 4 5 1 3 1 4 2", 0),  # area 4's second visit in a
])                                                                # dim cluster beside it
def test_corners_driven_past_are_not_visits(shipped_net, rig, route, seed):
    from inspectlang.sim.operator import record_demo

    demo = record_demo(rig, route, seed=seed, keep_left=rig == "hard_weave")
    result = infer([demo], attribution=shipped_net, config=SMALL, progress=False)
    expected = route.split() if route.startswith("1") else ["1"] + route.split()
    assert list(result.demos[0].sequence) == expected


def test_the_human_like_operator_stops_in_halls_and_varies_its_inspections():
    from inspectlang.sim.human import HumanStyle, record_human

    rig = Rig.load("default")
    demo = record_human(rig, "2 3 4 1", seed=3)
    again = record_human(rig, "2 3 4 1", seed=3)
    assert demo.operator == "human" and np.array_equal(demo.pose, again.pose)  # seeded
    assert [g for g, _ in demo.truth.arrivals] == ["2", "3", "4", "1"]
    speed = np.hypot(*demo.velocity[:, :2].T)
    moving = speed[speed > 0.05]
    assert moving.std() > 0.08  # its speed varies, the script's is mostly top speed
    assert (demo.action == -1).mean() > 0.5  # driven by (v, omega) commands
    stops = _stops(demo)
    in_areas = [s for s in stops if _near_area(rig, demo.pose[s[0], :2], 1.0)]
    in_halls = [s for s in stops if not _near_area(rig, demo.pose[s[0], :2], 2.5)]
    assert len(in_areas) == 4 and all(0.9 <= d <= 10.1 for _, d in in_areas)
    assert in_halls  # short stops away from the areas
    assert HumanStyle().pause == (1.0, 10.0)


def _stops(demo):
    """(first step, seconds) of each stretch of standing longer than 0.3 s."""
    still = standing(demo.t, demo.pose, demo.velocity[:, :2], CONFIG)
    out, start = [], None
    for i, s in enumerate(np.append(still, False)):
        if s and start is None:
            start = i
        elif not s and start is not None:
            if i - start > 3:
                out.append((start, (i - start) * 0.1))
            start = None
    return out


def _near_area(rig, xy, margin):
    return any(np.hypot(a.x - xy[0], a.y - xy[1]) <= a.radius + margin for a in rig.areas.values())


@pytest.mark.parametrize("seed", [0, 1])
def test_human_stops_in_halls_are_not_goals_and_short_inspections_are(shipped_net, seed):
    from dataclasses import replace

    from inspectlang.sim.human import HumanStyle, record_human

    style = replace(HumanStyle(), pause=(1.0, 1.5), stop_rate=0.2)  # short inspections, many stops
    demo = record_human("default", "3 2 4 1 3", seed=seed, style=style)
    result = infer([demo], attribution=shipped_net, config=SMALL, progress=False)
    assert list(result.demos[0].sequence) == ["1", "3", "2", "4", "1", "3"]


def test_one_area_one_name_across_demonstrations_on_ten_seeds(shipped_net):
    """Different routes on different layouts of one deck, inferred together with generic names
    (``name_radius = 0``: no rig names to lean on): each physical area gets one name in all
    of them, and different areas different names."""
    from dataclasses import replace

    from inspectlang.sim.operator import record_demo
    from inspectlang.sim.scatter import scattered_rig

    config = replace(SMALL, sis=replace(SMALL.sis, n_particles=400),
                     segment=replace(SMALL.segment, name_radius=0.0))
    for seed in range(10):
        rng = np.random.default_rng(seed)
        demos = []
        for k, base in enumerate(("west_barrels", "default")):
            route = random_route(Rig.load(base).areas, rng, 3, "1", 0.34)
            layout = scattered_rig(base, route, 2, seed) if k == 1 else base
            demos.append(record_demo(layout, route, seed=seed * 10 + k))
        result = infer(demos, attribution=shipped_net, config=config, progress=False)
        naming: dict[str, str] = {}
        for demo, inferred in zip(demos, result.demos):
            truth = ("1",) + demo.truth.route
            assert len(inferred.sequence) == len(truth), (seed, truth, inferred.sequence)
            for area, name in zip(truth, inferred.sequence):
                assert naming.setdefault(area, name) == name, (seed, area, naming, name)
        assert len(set(naming.values())) == len(naming)


def test_demo_record_and_batch_take_the_human_like_operator(tmp_path):
    from inspectlang.cli import main
    from inspectlang.sim.batch import plan_batch
    from inspectlang.sim.demo import Demonstration

    out = tmp_path / "h.npz"
    assert main(["demo", "record", "--rig", "default", "--route", "2 1", "--operator", "human",
                 "-o", str(out), "--no-progress"]) == 0
    assert Demonstration.load(out).operator == "human"
    jobs = plan_batch(["default"], "2 1", 2, tmp_path, operator="human", scatter=2)
    assert [p.rsplit("/", 1)[-1] for p in (j.path for j in jobs)] == \
        ["default-scatter2-human-s0.npz", "default-scatter2-human-s1.npz"]
