"""Jobs spread over worker processes, which never hang and name what failed.

Every pool of the project (recording the demonstrations, ingest, the rounds' rollouts, the
closed-loop trials) runs through ``run_parallel``. A job that raises fails the run with an
error naming the job. A worker process that dies (killed, out of memory, a crash inside a
native library) breaks the pool: the jobs it had not finished are run again one at a time,
each in a fresh process, and a job whose process dies again fails the run with an error
naming it. ``multiprocessing.Pool`` is not used: it loses the task of a worker that dies and
waits for it forever.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context


class WorkerError(RuntimeError):
    """A job of a pool that could not be done, by name: it raised, or its process died twice."""


def _pool(workers: int, initializer, initargs) -> ProcessPoolExecutor:
    # spawn, not fork: a forked worker inherits the parent's threads (torch's, ONNX Runtime's) mid-state
    return ProcessPoolExecutor(workers, mp_context=get_context("spawn"), initializer=initializer, initargs=initargs)


def run_parallel(fn: Callable, jobs: Iterable, workers: int, name: Callable[[object], str], *,
                 initializer: Callable | None = None, initargs: tuple = (), error: type[Exception] = WorkerError,
                 ordered: bool = False, say: Callable[[str], None] = print) -> Iterator[tuple[int, object]]:
    """Yield ``(index, fn(job))`` for every job, as each finishes (``ordered``: in the jobs' order).

    ``workers`` <= 1 runs the jobs in this process (``initializer`` first). ``name(job)`` is how
    an error names a job ("trial 18-seen-...", "episode scene01_trial00"); ``error`` is the
    exception raised; ``say`` prints the one line that announces a rerun after a worker died.
    ``fn``, ``initializer`` and the jobs must pickle (module-level functions)."""
    jobs = list(jobs)

    def failed(i: int, e: BaseException):
        return error(f"{name(jobs[i])}: {type(e).__name__}: {e}")

    pairs = _run(fn, jobs, workers, initializer, initargs, failed, name, error, say)
    yield from _ordered(pairs) if ordered else pairs


def _ordered(pairs: Iterator[tuple[int, object]]) -> Iterator[tuple[int, object]]:
    waiting: dict[int, object] = {}
    following = 0
    for i, result in pairs:
        waiting[i] = result
        while following in waiting:
            yield following, waiting.pop(following)
            following += 1


def _run(fn, jobs, workers, initializer, initargs, failed, name, error, say):
    if workers <= 1:
        if initializer is not None:
            initializer(*initargs)
        for i, job in enumerate(jobs):
            try:
                result = fn(job)
            except Exception as e:  # noqa: BLE001 - named and re-raised
                raise failed(i, e) from e
            yield i, result
        return
    done: set[int] = set()
    pool = _pool(workers, initializer, initargs)
    try:
        futures = {pool.submit(fn, job): i for i, job in enumerate(jobs)}
        pending = set(futures)
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                i = futures.pop(fut)  # a finished job's result is let go once yielded (ingest's are frames)
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    raise
                except Exception as e:  # noqa: BLE001 - named and re-raised
                    raise failed(i, e) from e
                done.add(i)
                yield i, result
    except BrokenProcessPool:
        pool.shutdown(wait=True, cancel_futures=True)
        lost = [i for i in range(len(jobs)) if i not in done]
        say(f"a worker process died; running the {len(lost)} unfinished jobs again, one at a time")
        for i in lost:
            alone = _pool(1, initializer, initargs)
            try:
                result = alone.submit(fn, jobs[i]).result()
            except BrokenProcessPool:
                raise error(f"{name(jobs[i])}: its worker process died, twice (in the pool and alone)") from None
            except Exception as e:  # noqa: BLE001 - named and re-raised
                raise failed(i, e) from e
            finally:
                alone.shutdown(wait=True, cancel_futures=True)
            yield i, result
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
