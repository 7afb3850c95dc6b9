"""`evaluate inference` streams each finished job to scores.jsonl and resumes: a rerun with the
same settings runs only the missing jobs and ends with the scores.json of an uninterrupted run."""

import json

import pytest

from inspectlang.cli import main
from inspectlang.evaluate import inference

ARGS = ["evaluate", "inference", "--rigs", "default", "--particles", "20", "--route-length", "1",
        "--no-progress"]


@pytest.fixture(autouse=True)
def no_figure(monkeypatch):
    """inference.png is not what these tests are about (drawing it costs a second a run)."""
    import inspectlang.plots.inference

    monkeypatch.setattr(inspectlang.plots.inference, "evaluation_figure", lambda rows, path: None)


@pytest.fixture
def ran(monkeypatch):
    """The seeds of the jobs actually run (in this process), in the order they ran."""
    seeds = []
    real = inference.score_job

    def counting(job):
        seeds.append(job.seed)
        return real(job)

    monkeypatch.setattr(inference, "score_job", counting)
    return seeds


def _untimed(path):
    return [{k: v for k, v in s.items() if k != "seconds"} for s in json.loads(path.read_text())]


def test_an_interrupted_sweep_runs_only_the_missing_jobs(tmp_path, ran, monkeypatch, capsys):
    full, part = tmp_path / "full", tmp_path / "part"
    assert main(ARGS + ["--seeds", "3", "--out", str(full)]) == 0 and ran == [0, 1, 2]
    counting = inference.score_job

    def ctrl_c_on_the_second(job):
        if job.seed == 1:
            raise KeyboardInterrupt
        return counting(job)

    monkeypatch.setattr(inference, "score_job", ctrl_c_on_the_second)
    assert main(ARGS + ["--seeds", "3", "--out", str(part)]) == 130
    assert "1 of 3 demonstrations are done" in capsys.readouterr().err
    kept = (part / "scores.jsonl").read_text()
    assert [json.loads(line)["seed"] for line in kept.splitlines()] == [0]
    cut = (full / "scores.jsonl").read_text().splitlines()[2][:90]  # seed 2, cut short by a kill
    (part / "scores.jsonl").write_text(kept + kept + cut)  # and seed 0 twice
    monkeypatch.setattr(inference, "score_job", counting)
    del ran[:]
    assert main(ARGS + ["--seeds", "3", "--out", str(part)]) == 0
    assert ran == [1, 2]
    assert "kept 1 demonstration of an earlier evaluation" in capsys.readouterr().err
    lines = (part / "scores.jsonl").read_text().splitlines()
    assert [json.loads(line)["seed"] for line in lines] == [0, 1, 2] and lines[0] == kept.strip()
    assert _untimed(part / "scores.json") == _untimed(full / "scores.json")
    assert len(_untimed(full / "scores.json")) == 9  # ours, baseline, baseline-areas per seed


def test_other_settings_or_no_resume_start_afresh_and_more_seeds_extend(tmp_path, ran):
    out = tmp_path / "out"
    run = lambda *more: main(ARGS + ["--out", str(out), *more])  # noqa: E731
    assert run("--seeds", "2") == 0 and ran == [0, 1]
    first = (out / "scores.json").read_bytes()
    assert run("--seeds", "2") == 0 and ran == [0, 1]  # nothing left to run
    assert (out / "scores.json").read_bytes() == first  # every record kept, timings and all
    assert run("--seeds", "3") == 0 and ran == [0, 1, 2]  # one more seed: only it runs
    assert run("--seeds", "2", "--particles", "30") == 0 and ran[3:] == [0, 1]
    assert json.loads((out / "scores.settings.json").read_text())["particles"] == 30
    assert len((out / "scores.jsonl").read_text().splitlines()) == 2
    assert run("--seeds", "2", "--particles", "30", "--no-resume") == 0 and ran[5:] == [0, 1]


def test_a_job_record_reads_back_as_it_was_written():
    from dataclasses import asdict

    score = inference.DemoScore("default", 0, "ours", ("1", "2"), ("1",), False, 1, None, 0.0,
                                3, 0.5)
    record = inference.JobScores("default", "scripted", 0, (score,))
    assert inference.JobScores.from_json(json.loads(json.dumps(asdict(record)))) == record
    with pytest.raises(TypeError):
        inference.JobScores.from_json({"rig": "default", "seed": 0})
