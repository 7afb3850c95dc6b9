"""Segmentation settings away from their defaults, each checked for the effect it is there for.

The default spread limit (1 m) usually decides the cluster count by itself, so the
Kneedle elbow is tested here with the limit out of the way, against the definition
in ``choose_k``'s docstring computed from the returned inertia curve.
"""

import numpy as np
import pytest

from inspectlang.inference.segment import (SegmentConfig, choose_k, classify, cluster,
                                           name_clusters, neff_peaks)
from tests.inference.test_segment import LAYOUTS, cloud

NO_SPREAD_LIMIT = 1e6  # m: every k's clusters fit, so only the elbow decides


def kneedle(inertia: np.ndarray) -> int:
    """The k (from 1) farthest below the chord of the inertia curve, both axes scaled to [0, 1]."""
    x = np.linspace(0.0, 1.0, len(inertia))
    y = (inertia - inertia[-1]) / (inertia[0] - inertia[-1])
    return int(np.argmax((1.0 - x) - y)) + 1


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
@pytest.mark.parametrize("seed", range(2))
def test_without_a_spread_limit_the_count_is_the_kneedle_elbow(layout, seed):
    points = cloud(LAYOUTS[layout], seed=seed)
    k, inertia = choose_k(points, k_max=10, seed=seed, max_spread=NO_SPREAD_LIMIT)
    assert len(inertia) == 10
    assert k == kneedle(inertia)


def test_four_corners_have_their_knee_at_four():
    # Four tight areas far apart: the inertia curve bends sharply at k = 4.
    points = cloud(LAYOUTS["corners"], spread=0.2)
    k, inertia = choose_k(points, k_max=10, max_spread=NO_SPREAD_LIMIT)
    assert k == 4
    assert inertia[3] < 0.05 * inertia[2]


def test_the_spread_limit_raises_the_count_where_the_elbow_stops_early():
    # Evenly spaced places along a line: the elbow alone answers 3 for 5 places.
    points = cloud(LAYOUTS["line"])
    elbow, _ = choose_k(points, k_max=12, max_spread=NO_SPREAD_LIMIT)
    assert elbow == 3
    assert choose_k(points, k_max=12, max_spread=1.0)[0] == 5
    # A limit below the clouds' own spread (0.3 m) splits real places: k runs up to k_max.
    assert choose_k(points, k_max=12, max_spread=0.05)[0] == 12


def test_k_max_caps_the_count_and_the_curve():
    points = cloud(LAYOUTS["six"])
    k, inertia = choose_k(points, k_max=4)
    assert k <= 4 and len(inertia) == 4
    assert choose_k(points, k_max=12)[0] == 6
    labels, centres = cluster(points, SegmentConfig(k_max=3))
    assert len(centres) <= 3 and set(labels) == set(range(len(centres)))


def test_a_smaller_merge_radius_keeps_close_places_apart():
    points = np.concatenate([cloud([(5, 5)], spread=0.05), cloud([(5.6, 5)], spread=0.05, seed=1),
                             cloud([(15, 15)], spread=0.05)])
    fine = 0.2  # m: a spread limit that makes K-means split the two places 0.6 m apart
    assert len(cluster(points, SegmentConfig(max_spread=fine))[1]) == 2  # within the default 1 m: merged
    labels, centres = cluster(points, SegmentConfig(max_spread=fine, merge_radius=0.3))
    assert len(centres) == 3
    assert sorted(np.round(centres[:, 0], 1).tolist()) == [5.0, 5.6, 15.0]
    # merging wider than any gap leaves one goal
    assert len(cluster(points, SegmentConfig(max_spread=fine, merge_radius=20.0))[1]) == 1


def test_the_same_seed_gives_the_same_clusters():
    points = cloud(LAYOUTS["uneven"], seed=3)
    a = cluster(points, SegmentConfig(seed=5))
    b = cluster(points, SegmentConfig(seed=5))
    assert np.array_equal(a[0], b[0]) and a[1].tobytes() == b[1].tobytes()
    # well separated places come out the same from any initialisation
    c = cluster(points, SegmentConfig(seed=6))
    assert np.allclose(np.sort(a[1], axis=0), np.sort(c[1], axis=0))


def test_the_visiting_threshold_decides_which_goals_are_areas():
    saliency = np.array([0.2, 0.5, 0.6, 0.85])
    assert classify(saliency, SegmentConfig()).tolist() == [False, True, True, True]
    assert classify(saliency, SegmentConfig(visiting_threshold=0.8)).tolist() == [False, False, False, True]
    assert classify(saliency, SegmentConfig(split=False)).tolist() == [True] * 4  # the baseline


def test_the_name_radius_decides_how_far_a_place_name_reaches():
    places = {"visiting": {"1": (2.5, 2.5)}}
    centres = np.array([[4.5, 2.5]])  # 2 m from area 1
    assert name_clusters(centres, ["visiting"], np.array([0]), places, SegmentConfig()) == ["1"]
    assert name_clusters(centres, ["visiting"], np.array([0]), places,
                         SegmentConfig(name_radius=1.5)) == ["g1"]


def gaussian_peaks(centres, n=400, width=8.0, height=900.0, floor=10.0):
    t = np.arange(n)
    return floor + height * sum(np.exp(-0.5 * ((t - c) / width) ** 2) for c in centres)


def test_distance_steps_is_the_shortest_controller():
    neff = gaussian_peaks([100, 130, 300])
    assert len(neff_peaks(neff, 1000, SegmentConfig())) == 3  # 30 steps apart: two controllers
    merged = neff_peaks(neff, 1000, SegmentConfig(distance_steps=50))
    assert len(merged) == 2 and abs(merged[-1] - 300) <= 2


def test_prominence_is_how_far_a_peak_must_rise():
    neff = 500.0 + gaussian_peaks([200], floor=0.0, height=30.0)  # rises 3 % of N
    assert len(neff_peaks(neff, 1000, SegmentConfig())) == 0
    (peak,) = neff_peaks(neff, 1000, SegmentConfig(prominence=0.01))
    assert abs(peak - 200) <= 2


def test_smoothing_hides_single_step_spikes():
    neff = np.full(300, 500.0)
    neff[50::60] = 700.0  # one-step spikes, 60 steps apart
    assert len(neff_peaks(neff, 1000, SegmentConfig())) == 0  # averaged over 5 steps: +40 < 50
    spikes = neff_peaks(neff, 1000, SegmentConfig(smooth_steps=1))
    assert spikes.tolist() == [50, 110, 170, 230, 290]


def test_candidates_all_at_one_place_make_one_goal():
    points = np.tile([[4.0, 7.0]], (6, 1))
    k, inertia = choose_k(points, k_max=8)
    assert k == 1 and len(inertia) == 1
    labels, centres = cluster(points, SegmentConfig())
    assert labels.tolist() == [0] * 6 and centres.tolist() == [[4.0, 7.0]]
    # a few micrometres apart is still one place
    jittered = points + 1e-6 * np.arange(12).reshape(6, 2)
    assert choose_k(jittered, k_max=8)[0] == 1


def test_no_candidates_is_a_clear_error():
    from inspectlang.errors import InferenceError

    with pytest.raises(InferenceError) as info:
        cluster(np.zeros((0, 2)), SegmentConfig())
    assert info.value.message == "no candidate goals to cluster: the N_eff trace has no peaks"
    assert info.value.hint == "the demonstration may be too short or the robot never moved"


def test_the_seed_fixes_the_whole_inertia_curve():
    points = cloud(LAYOUTS["six"], seed=2)
    a = choose_k(points, k_max=12, seed=3)[1]
    b = choose_k(points, k_max=12, seed=3)[1]
    assert a.tobytes() == b.tobytes()


def test_the_baseline_clusters_every_goal_as_visiting():
    from inspectlang.inference.segment import split_and_cluster

    points = cloud(LAYOUTS["corners"], spread=0.2)
    saliency = np.linspace(0.0, 1.0, len(points))
    labels, centres, kinds = split_and_cluster(points, saliency, SegmentConfig(split=False))
    assert kinds == ["visiting"] * 4 and len(centres) == 4
    assert classify(saliency, SegmentConfig(split=False)).dtype == bool


def test_generic_names_skip_a_place_name_already_taken():
    places = {"visiting": {"g1": (2.5, 2.5)}}  # a rig may call a place g1 itself
    centres = np.array([[2.6, 2.5], [10.0, 10.0], [15.0, 3.0]])
    names = name_clusters(centres, ["visiting"] * 3, np.array([0, 1, 2]), places, SegmentConfig())
    assert names == ["g1", "g2", "g3"]
    names = name_clusters(centres, ["visiting"] * 3, np.array([2, 1, 0]), places, SegmentConfig())
    assert names == ["g1", "g3", "g2"]  # generic names go in order of first visit


def test_a_peak_can_be_the_first_step():
    # The recording starts while one controller is clearly running; N_eff only falls.
    neff = 50.0 + 900.0 * np.exp(-np.arange(200) / 20.0)
    assert neff_peaks(neff, 1000, SegmentConfig()).tolist() == [0]


def test_cluster_statistics():
    from inspectlang.inference.segment import summarise

    points = np.array([[0.0, 0.0], [2.0, 0.0], [10.0, 10.0]])
    labels = np.array([0, 0, 1])
    centres = np.array([[1.0, 0.0], [10.0, 10.0]])
    spread, support, saliency = summarise(points, labels, centres, np.array([0.2, 0.4, 0.9]))
    assert spread.tolist() == [1.0, 0.0] and support.tolist() == [2, 1]
    assert saliency.tolist() == pytest.approx([0.3, 0.9])
