"""ehil.parallel.run_parallel, the pool every stage's workers run in: results in order, a job
that raises named, a worker that dies rerun alone and, dying again, named; never a hang."""

import os
from pathlib import Path

import pytest

from ehil.parallel import WorkerError, run_parallel


def square(x):
    return x * x


def raises_on_three(x):
    if x == 3:
        raise ValueError("three is a bad number")
    return x


def dies_on_three(x):
    if x == 3:
        os._exit(9)
    return x


def dies_once_on_two(job):
    x, marker = job
    if x == 2 and not Path(marker).exists():
        Path(marker).write_text("died")
        os._exit(9)
    return x


def named(x):
    return f"job {x}"


@pytest.mark.parametrize("workers", [1, 2])
def test_every_job_once_and_in_order_when_asked(workers):
    pairs = list(run_parallel(square, range(7), workers, named, ordered=True))
    assert pairs == [(i, i * i) for i in range(7)]
    unordered = list(run_parallel(square, range(7), workers, named))
    assert sorted(unordered) == pairs


@pytest.mark.parametrize("workers", [1, 2])
def test_a_job_that_raises_fails_the_run_by_name(workers, bounded):
    with bounded(60), pytest.raises(WorkerError, match="job 3: ValueError: three is a bad number"):
        list(run_parallel(raises_on_three, range(6), workers, named))


def test_a_worker_that_dies_once_costs_its_jobs_a_rerun(tmp_path, bounded):
    said = []
    jobs = [(x, str(tmp_path / "marker")) for x in range(5)]
    with bounded(60):
        got = list(run_parallel(dies_once_on_two, jobs, 2, lambda j: f"job {j[0]}", ordered=True, say=said.append))
    assert (tmp_path / "marker").exists(), "the worker never died: the test tested nothing"
    assert got == [(i, i) for i in range(5)] and len(said) == 1 and "worker process died" in said[0]


def test_a_job_whose_worker_always_dies_fails_the_run_by_name_in_bounded_time(bounded):
    class Refused(WorkerError):
        pass

    with bounded(60), pytest.raises(Refused, match="job 3: its worker process died, twice"):
        list(run_parallel(dies_on_three, range(6), 2, named, error=Refused, say=lambda line: None))
