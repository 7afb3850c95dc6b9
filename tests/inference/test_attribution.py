"""The attribution network: training, saliency, safe files with clear errors."""

import json

import numpy as np
import pytest

from inspectlang.errors import ModelError
from inspectlang.inference import attribution
from inspectlang.inference.attribution import NetSpec, TrainConfig

TINY = NetSpec(size=24, widths=(4, 8), hidden=16)
QUICK = TrainConfig(epochs=3, every=10, progress=False)


@pytest.fixture(scope="module")
def tiny(tiny_corpus):
    return attribution.train(tiny_corpus, TINY, QUICK)


def test_training_reports_losses_and_learns(tiny):
    net, report = tiny
    assert len(report.train_rmse) == 3 and report.pairs > 50
    assert report.train_rmse[-1] < report.train_rmse[0]
    assert net.meta["epochs"] == 3


def test_training_is_deterministic_under_a_seed(tiny_corpus, tiny):
    again, _ = attribution.train(tiny_corpus, TINY, QUICK)
    poses = tiny_corpus[0].pose[:5]
    np.testing.assert_array_equal(tiny[0].predict(tiny_corpus[0].rig, poses),
                                  again.predict(tiny_corpus[0].rig, poses))


def test_saliency_is_a_normalised_map_over_the_deck(tiny, tiny_corpus):
    net, _ = tiny
    demo = tiny_corpus[0]
    maps = net.saliency(demo.rig, demo.pose[:3])
    assert maps.shape == (3, 24, 24)
    assert maps.min() >= 0 and np.allclose(maps.reshape(3, -1).max(1), 1.0)


def test_save_and_load_round_trip(tiny, tiny_corpus, tmp_path):
    net, _ = tiny
    net.save(tmp_path / "net.pt")
    loaded = attribution.load(tmp_path / "net.pt")
    poses = tiny_corpus[1].pose[:4]
    np.testing.assert_allclose(loaded.predict(tiny_corpus[1].rig, poses),
                               net.predict(tiny_corpus[1].rig, poses), rtol=1e-6)
    assert loaded.spec == TINY


def test_corrupt_weights_are_a_model_error(tiny, tmp_path):
    tiny[0].save(tmp_path / "net.pt")
    (tmp_path / "net.pt").write_bytes(b"not a torch file at all")
    with pytest.raises(ModelError, match="not a weights file inspectlang can load safely"):
        attribution.load(tmp_path / "net.pt")


def test_a_pickled_object_is_refused_without_unsafe_advice(tiny, tmp_path):
    import fractions

    import torch

    tiny[0].save(tmp_path / "net.pt")
    torch.save({"payload": fractions.Fraction(1, 3)}, tmp_path / "net.pt")  # not plain tensors
    with pytest.raises(ModelError) as caught:
        attribution.load(tmp_path / "net.pt")
    text = str(caught.value)
    assert "not a weights file inspectlang can load safely" in text
    assert "weights_only" not in text and "trust" not in text.lower()


def test_metadata_that_does_not_fit_the_weights_is_a_model_error(tiny, tmp_path):
    tiny[0].save(tmp_path / "net.pt")
    side = tmp_path / "net.pt.json"
    meta = json.loads(side.read_text())
    meta["spec"]["hidden"] = 99
    side.write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="do not match the architecture"):
        attribution.load(tmp_path / "net.pt")


def test_missing_files_and_foreign_metadata_are_model_errors(tiny, tmp_path):
    with pytest.raises(ModelError, match="not found"):
        attribution.load(tmp_path / "absent.pt")
    tiny[0].save(tmp_path / "net.pt")
    side = tmp_path / "net.pt.json"
    side.write_text('{"format": "something-else"}')
    with pytest.raises(ModelError, match="bad network metadata"):
        attribution.load(tmp_path / "net.pt")
    side.unlink()
    with pytest.raises(ModelError, match="metadata file net.pt.json is missing"):
        attribution.load(tmp_path / "net.pt")


def test_the_shipped_network_loads_and_lights_the_areas(shipped_net):
    from inspectlang.sim.rig import Rig

    rig = Rig.load("default")
    grid = attribution.grid_for(rig, shipped_net.spec)
    # robot in area 1 facing area 2: the saliency at area 2's marker beats the hall floor
    maps = shipped_net.saliency(rig, np.array([[2.5, 2.5, np.pi / 2], [2.5, 16.0, np.pi / 2]]))
    r, c = grid.cells(np.array([[2.5, 17.5], [2.5, 10.0]]))
    assert np.all(maps[:, r[0], c[0]] > 2 * maps[:, r[1], c[1]])
