"""Content-addressed stages: cached while inputs are unchanged, rerun after them otherwise."""

import json

from inspectlang.stages import Pipeline, Stage


def _stages(calls):
    def produce(ctx):
        calls.append("produce")
        (ctx.folder / "data.txt").write_text(str(ctx.params["n"]))
        return {"n": ctx.params["n"]}

    def consume(ctx):
        calls.append("consume")
        text = (ctx.input("produce").folder / "data.txt").read_text()
        (ctx.folder / "double.txt").write_text(str(2 * int(text)))
        return {"double": 2 * int(text)}

    return [Stage("produce", "p", produce, params={"n": 3}),
            Stage("consume", "c", consume, ("produce",))]


def _run(out, calls, **kw):
    pipeline = Pipeline(out, "test")
    return [pipeline.run(stage, **kw) for stage in _stages(calls)]


def test_second_run_reuses_every_stage(tmp_path):
    calls = []
    first = _run(tmp_path, calls)
    second = _run(tmp_path, calls)
    assert calls == ["produce", "consume"]
    assert [r.cached for r in first] == [False, False]
    assert [r.cached for r in second] == [True, True]
    assert second[1].summary == {"double": 6}


def test_changed_output_reruns_only_the_stages_after_it(tmp_path):
    calls = []
    _run(tmp_path, calls)
    (tmp_path / "produce" / "data.txt").write_text("5")  # a user edits a recorded file
    results = _run(tmp_path, calls)
    assert calls == ["produce", "consume", "consume"]
    assert results[0].cached and not results[1].cached
    assert results[1].summary == {"double": 10}


def test_interrupted_stage_runs_again(tmp_path):
    calls = []
    _run(tmp_path, calls)
    (tmp_path / "consume" / "manifest.json").unlink()  # as if killed before the manifest
    _run(tmp_path, calls)
    assert calls == ["produce", "consume", "consume"]


def test_manifest_records_file_hashes(tmp_path):
    _run(tmp_path, [])
    manifest = json.loads((tmp_path / "produce" / "manifest.json").read_text())
    assert set(manifest["files"]) == {"data.txt"}
    assert len(manifest["files"]["data.txt"]) == 64


def test_force_reruns(tmp_path):
    calls = []
    _run(tmp_path, calls)
    _run(tmp_path, calls, force=True)
    assert calls == ["produce", "consume"] * 2
