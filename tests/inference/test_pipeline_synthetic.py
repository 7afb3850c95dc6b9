"""The whole pipeline on synthetic traces of a known switching controller over the default deck."""

import numpy as np
import pytest

from inspectlang.errors import InferenceError
from inspectlang.inference.build import InferenceConfig, Trace, infer
from inspectlang.inference.prior import DeckGrid, Saliency
from inspectlang.inference.sis import SISConfig
from inspectlang.sim.rig import Rig

from .synthetic import drive

ROUTE = ["2", "3", "4", "1", "4", "3", "2", "1"]
FAST = InferenceConfig(sis=SISConfig(n_particles=400))


@pytest.fixture(scope="module")
def rig():
    return Rig.load("default")


def area_saliency(rig):
    """Saliency that peaks on the areas, as a trained attribution network's does."""
    grid = DeckGrid(rig.width, rig.height, 0.5)
    centres = grid.centres()
    area = np.zeros(grid.shape)
    for a in rig.areas.values():
        area = np.maximum(area, np.exp(-0.5 * ((centres[..., 0] - a.x) ** 2 + (centres[..., 1] - a.y) ** 2)))

    def source(trace, steps):
        return Saliency(np.broadcast_to(area, (len(steps), *grid.shape)).astype(np.float32), grid)
    return source


def trace_for(rig, route, seed, name="synthetic"):
    xy, vel, _ = drive([(rig.areas[g].x, rig.areas[g].y) for g in route],
                       start=rig.start[:2], seed=seed, dwell=15)
    pose = np.c_[xy, np.zeros(len(xy))]
    return Trace(name, np.arange(len(xy)) * 0.1, pose, vel, rig, (rig.width, rig.height))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sequence_equals_the_route_and_goals_sit_in_their_areas(rig, seed):
    result = infer([trace_for(rig, ROUTE, seed)], attribution=area_saliency(rig), config=FAST,
                   progress=False)
    assert list(result.demos[0].sequence) == ["1"] + ROUTE  # the robot starts inside area 1
    for name in set(ROUTE):
        goal = result.goals[name]
        assert goal.kind == "visiting"
        assert np.hypot(goal.x - rig.areas[name].x, goal.y - rig.areas[name].y) <= rig.areas[name].radius


def test_several_demonstrations_share_one_clustering(rig):
    a = trace_for(rig, ["2", "3", "2", "1"], 3, "a")
    b = trace_for(rig, ["4", "3", "4", "1"], 4, "b")
    result = infer([a, b], attribution=area_saliency(rig), config=FAST, progress=False)
    assert [list(d.sequence) for d in result.demos] == [["1", "2", "3", "2", "1"], ["1", "4", "3", "4", "1"]]
    segments = result.demos[0].segments  # origin -> 1 has no length: the robot starts in area 1
    assert [(s.from_, s.to) for s in segments] == [("1", "2"), ("2", "3"), ("3", "2"), ("2", "1")]
    assert all(s.start < s.end for s in segments)
    assert all(x.end == y.start for x, y in zip(segments, segments[1:]))


def test_without_a_rig_goals_get_generic_names_in_order_of_first_visit(rig):
    tr = trace_for(rig, ["2", "3", "2"], 5)
    bare = Trace(tr.name, tr.t, tr.pose, tr.velocity, None, tr.deck)
    result = infer([bare], attribution=False, config=FAST, progress=False)
    seq = list(result.demos[0].sequence)
    assert seq[0] == "g1" and all(s.startswith("g") for s in seq)


def test_same_seed_same_goals(rig):
    tr = trace_for(rig, ["2", "3"], 6)
    one = infer([tr], attribution=area_saliency(rig), config=FAST, progress=False)
    two = infer([tr], attribution=area_saliency(rig), config=FAST, progress=False)
    assert one.to_json() == two.to_json()


def test_no_demonstrations_is_an_error():
    with pytest.raises(InferenceError, match="no demonstrations"):
        infer([], progress=False)


def test_ours_keeps_goals_off_an_obstacle_beside_the_path_where_the_baseline_does_not():
    from inspectlang.sim.rig import Obstacle

    rig = Rig.load("default").with_obstacle(Obstacle.make("b1", "barrel", 2.5, 10.0))
    barrel = rig.obstacle("b1")
    grid = DeckGrid(rig.width, rig.height, 0.25)
    centres = grid.centres()
    salient = np.zeros(grid.shape)
    for x, y in [(2.5, 2.5), (2.5, 17.5), (barrel.x, barrel.y)]:  # areas and the barrel
        salient = np.maximum(salient, np.exp(-0.5 * ((centres[..., 0] - x) ** 2 + (centres[..., 1] - y) ** 2) / 0.09))

    def source(trace, steps):
        return Saliency(np.broadcast_to(salient, (len(steps), *grid.shape)).astype(np.float32), grid)

    # head for the barrel, swerve round it 1.3 m to the east, go on to area 2
    xy, vel, _ = drive([(2.5, 8.7), (3.8, 10.0), (2.5, 11.3), (2.5, 17.5)], start=(2.5, 2.5),
                       seed=0, dwell=0, reach=0.4)
    trace = Trace("swerve", np.arange(len(xy)) * 0.1, np.c_[xy, np.zeros(len(xy))], vel, rig, (20, 20))

    def closest(baseline):
        result = infer([trace], attribution=source, baseline=baseline, config=FAST, progress=False)
        goals = result.demos[0].peak_goals
        return float(np.min(np.hypot(goals[:, 0] - barrel.x, goals[:, 1] - barrel.y)))

    ours, baseline = closest(False), closest(True)
    assert ours > barrel.radius + 0.5
    assert baseline < ours - 0.5
