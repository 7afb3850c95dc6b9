"""The evaluations' job loop (evaluate.jobs): records stream to the file, Ctrl-C keeps what finished."""

import json
from dataclasses import dataclass

from inspectlang.evaluate.jobs import run_jobs


@dataclass(frozen=True)
class Square:
    n: int
    square: int


def square(n: int) -> Square:
    return Square(n, n * n)


class Bar:
    def __init__(self):
        self.ticks, self.closed = 0, False

    def update(self, n):
        self.ticks += n

    def close(self):
        self.closed = True


def test_in_process_jobs_run_in_order_and_stream_one_json_line_each(tmp_path):
    bar, out = Bar(), tmp_path / "records.jsonl"
    records, interrupted = run_jobs([1, 2, 3], square, lambda: bar, records_file=out)
    assert records == [Square(1, 1), Square(2, 4), Square(3, 9)] and not interrupted
    assert [json.loads(line) for line in out.read_text().splitlines()] == [
        {"n": 1, "square": 1}, {"n": 2, "square": 4}, {"n": 3, "square": 9}]
    assert bar.ticks == 3 and bar.closed


def test_ctrl_c_returns_the_records_that_finished(tmp_path):
    def run(n):
        if n == 3:
            raise KeyboardInterrupt
        return square(n)

    bar, out = Bar(), tmp_path / "records.jsonl"
    records, interrupted = run_jobs([1, 2, 3, 4], run, lambda: bar, records_file=out)
    assert records == [Square(1, 1), Square(2, 4)] and interrupted
    assert len(out.read_text().splitlines()) == 2 and bar.closed


def test_worker_processes_return_every_record():
    bar = Bar()
    records, interrupted = run_jobs(range(5), square, lambda: bar, workers=2)
    assert sorted(records, key=lambda r: r.n) == [square(n) for n in range(5)] and not interrupted
    assert bar.ticks == 5 and bar.closed
