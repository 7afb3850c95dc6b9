"""A hostile attribution sidecar (issue 18, item 9) is a ModelError naming the sidecar,
found before any network is built."""

import json

import pytest

from inspectlang.cli import main
from inspectlang.errors import ModelError
from inspectlang.inference import attribution
from inspectlang.inference.attribution import AttributionNet, NetSpec, build_module

SPEC = NetSpec(size=16, widths=(2, 2), hidden=4)


@pytest.fixture
def net(tmp_path):
    path = tmp_path / "net.pt"
    AttributionNet(SPEC, build_module(SPEC)).save(path)
    return path


def _with_sidecar(path, change):
    side = path.with_name(path.name + ".json")
    meta = json.loads(side.read_text())
    side.write_text(json.dumps(change(meta)))
    return side


def _spec(**fields):
    def change(meta):
        meta["spec"].update(fields)
        return meta
    return change


@pytest.mark.parametrize("change, message", [
    (lambda meta: [1], "holds list, not a JSON object"),
    (lambda meta: "text", "holds str, not a JSON object"),
    (_spec(widths=[-4, 8]), "'spec.widths[0]' is -4, outside 1 to 1024"),
    (_spec(size=1_000_000), "'spec.size' is 1000000, outside 8 to 1024"),
    (_spec(size=1024, widths=[1024, 1024], hidden=65536), "weights, more than 20,000,000"),
    (_spec(hidden=2.5), "'spec.hidden' must be a whole number, not 2.5"),
    (_spec(hidden=True), "'spec.hidden' must be a whole number, not True"),
    (_spec(widths=[]), "lists 0 layers"),
    (_spec(widths="88"), "must be a list"),
    (_spec(deck_channels=7), "'spec.deck_channels' is 7, outside 1 to 3"),
    (lambda meta: {**meta, "spec": None}, "'spec' must be an object"),
])
def test_a_bad_sidecar_is_a_model_error_naming_it(net, change, message):
    side = _with_sidecar(net, change)
    with pytest.raises(ModelError) as caught:
        attribution.load(net)
    assert message in str(caught.value)
    assert caught.value.file == str(side) and caught.value.hint


def test_a_deeply_nested_sidecar_is_a_model_error(net):
    side = net.with_name(net.name + ".json")
    side.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ModelError, match="nested too deeply"):
        attribution.load(net)


def test_infer_with_a_bad_sidecar_exits_with_the_message(net, tmp_path, capsys, demos):
    side = _with_sidecar(net, _spec(size=1_000_000))
    demo = demos("default", 0, ("2",)).save(tmp_path / "d.npz")
    assert main(["infer", str(demo), "--attribution", str(net), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"{side}: error: bad network metadata: 'spec.size' is 1000000")
    assert "Traceback" not in err


def test_the_shipped_network_is_within_the_limits():
    assert attribution.weight_count(NetSpec()) < attribution.MAX_WEIGHTS
