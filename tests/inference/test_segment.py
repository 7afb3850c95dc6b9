"""Segmentation: N_eff peaks, the elbow across seeds and layouts, names, collapsing."""

import numpy as np
import pytest

from inspectlang.inference.segment import (SegmentConfig, choose_k, cluster, collapse,
                                           name_clusters, neff_peaks, split_and_cluster)


def cloud(centres, per=6, spread=0.3, seed=0):
    rng = np.random.default_rng(seed)
    return np.concatenate([np.asarray(c) + spread * rng.standard_normal((per, 2)) for c in centres])


LAYOUTS = {
    "corners": [(2.5, 2.5), (2.5, 17.5), (17.5, 17.5), (17.5, 2.5)],
    "line": [(2, 5), (7, 5), (12, 5), (17, 5), (17, 12)],
    "six": [(2, 2), (2, 10), (2, 18), (18, 2), (18, 10), (18, 18)],
    "uneven": [(3, 3), (3, 8), (15, 15), (16, 4)],
}


@pytest.mark.parametrize("layout", sorted(LAYOUTS))
@pytest.mark.parametrize("seed", range(4))
def test_elbow_finds_the_number_of_places_across_seeds_and_layouts(layout, seed):
    centres = LAYOUTS[layout]
    rng = np.random.default_rng(seed)
    points = cloud(centres, per=int(rng.integers(4, 9)), seed=seed)
    k, inertia = choose_k(points, k_max=12, seed=seed)
    assert k == len(centres)
    assert np.all(np.diff(inertia) <= 1e-9)


def test_plain_second_difference_would_answer_two_where_the_elbow_does_not():
    points = cloud(LAYOUTS["six"], seed=1)
    k, inertia = choose_k(points, k_max=12)
    second_difference = np.diff(inertia, 2)
    assert int(np.argmax(second_difference)) + 2 == 2  # the failure docs/method.md warns of
    assert k == 6


def test_split_keeps_hall_goals_from_dragging_area_centres():
    areas = LAYOUTS["corners"]
    hall = np.array([[2.5, y] for y in np.linspace(5, 15, 8)] + [[x, 17.5] for x in np.linspace(5, 15, 8)])
    points = np.concatenate([cloud(areas, spread=0.2), hall])
    saliency = np.concatenate([np.full(24, 0.9), np.full(len(hall), 0.1)])
    labels, centres, kinds = split_and_cluster(points, saliency, SegmentConfig())
    visiting = centres[np.array(kinds) == "visiting"]
    assert len(visiting) == 4
    for a in areas:
        assert np.min(np.hypot(*(visiting - a).T)) < 0.4
    assert "transit" in kinds


def test_close_clusters_merge_into_one_goal():
    points = np.concatenate([cloud([(5, 5)], spread=0.05), cloud([(5.5, 5)], spread=0.05, seed=1),
                             cloud([(15, 15)], spread=0.05)])
    labels, centres = cluster(points, SegmentConfig(merge_radius=1.0))
    assert len(centres) == 2


def test_neff_peaks_found_at_plateaus_including_the_end():
    t = np.arange(400)
    neff = 10 + 900 * (np.exp(-0.5 * ((t - 100) / 15) ** 2) + np.exp(-0.5 * ((t - 250) / 15) ** 2))
    neff[370:] = 950  # standing at the last goal until the recording stops
    peaks = neff_peaks(neff, 1000, SegmentConfig())
    assert [abs(p - c) <= 3 for p, c in zip(peaks, (100, 250))] == [True, True]
    assert len(peaks) == 3 and peaks[-1] >= 370


def test_small_wiggles_are_not_peaks():
    rng = np.random.default_rng(0)
    neff = 500 + 5 * rng.standard_normal(300)
    assert len(neff_peaks(neff, 1000, SegmentConfig())) == 0


def test_names_nearest_place_else_generic_in_order_of_first_visit():
    places = {"visiting": {"1": (2.5, 2.5), "2": (2.5, 17.5)}, "transit": {"1W": (1.5, 10.0)}}
    centres = np.array([[2.4, 17.0], [10.0, 10.0], [2.0, 3.0], [1.4, 9.0], [2.6, 16.0]])
    kinds = ["visiting", "visiting", "visiting", "transit", "visiting"]
    names = name_clusters(centres, kinds, np.array([3, 1, 0, 2, 4]), places, SegmentConfig())
    assert names[0] == "2" and names[2] == "1" and names[3] == "1W"
    # a second cluster at area 2 is farther than the first: it gets a generic name
    assert names[1] == "g1" and names[4] == "g2"
    assert name_clusters(centres[:2], kinds[:2], np.array([1, 0]), None, SegmentConfig()) == ["g2", "g1"]


def test_collapse_removes_consecutive_repeats_only():
    assert collapse(["1", "1", "2", "1", "1", "3", "3"]) == ["1", "2", "1", "3"]
    assert collapse([]) == []
