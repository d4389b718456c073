"""Run a list of independent jobs in this process or on a process pool.

Generic: a job is any picklable value and the job function any picklable
callable (a module-level function or a ``functools.partial`` of one). Results
come back to the calling process, which alone writes files and the database.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

J = TypeVar("J")
R = TypeVar("R")


class JobFailed(Exception):
    """A job function raised; ``job`` is the job, the original error is ``__cause__``."""

    def __init__(self, job: Any, error: BaseException) -> None:
        super().__init__(f"{type(error).__name__}: {error}")
        self.job = job


def default_workers() -> int:
    """The cores this process may use."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def _mp_context() -> multiprocessing.context.BaseContext:
    # fork: workers start fast and inherit the loaded modules. The pool forks
    # all its workers at the first submit, before it starts any thread of its own.
    return multiprocessing.get_context("fork" if sys.platform == "linux" else "spawn")


def _init_worker(parent_pid: int) -> None:
    # Ctrl-C goes to the whole process group; only the parent decides what stops.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # A parent killed with -9 cannot shut its pool down: have the kernel end the
    # workers with it (Linux), else they would wait on the call queue forever.
    if sys.platform == "linux":
        import ctypes

        pr_set_pdeathsig = 1
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def _timed(fn: Callable[[J], R], job: J) -> tuple[R, float]:
    start = time.perf_counter()
    result = fn(job)
    return result, time.perf_counter() - start


def execute(
    jobs: Sequence[J],
    fn: Callable[[J], R],
    *,
    workers: int,
    on_done: Callable[[J, R, float], None],
) -> None:
    """Call ``fn(job)`` for every job and ``on_done(job, result, wall_time_s)`` as each finishes.

    ``workers == 1`` runs in this process in the given order; more use a
    process pool, submitting in the given order with at most ``2 * workers``
    in flight, so results arrive in any order. ``on_done`` always runs in the
    calling process.

    On KeyboardInterrupt no new job starts; jobs already running on the pool
    are finished and handed to ``on_done``; then KeyboardInterrupt propagates.
    When a job raises, no new job starts, running ones are collected likewise,
    and :class:`JobFailed` is raised from the error.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if workers == 1 or len(jobs) <= 1:
        for job in jobs:
            try:
                result, wall = _timed(fn, job)
            except Exception as err:
                raise JobFailed(job, err) from err
            on_done(job, result, wall)
        return
    call = functools.partial(_timed, fn)
    pool = cf.ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)),
        mp_context=_mp_context(),
        initializer=_init_worker,
        initargs=(os.getpid(),),
    )
    pending = iter(jobs)
    running: dict[cf.Future, J] = {}
    failure: JobFailed | None = None

    def refill() -> None:
        while len(running) < 2 * workers:
            job = next(pending, None)
            if job is None:
                return
            running[pool.submit(call, job)] = job

    def collect(futures: set[cf.Future]) -> None:
        nonlocal failure
        for fut in futures:
            job = running.pop(fut)
            if fut.cancelled():
                continue
            err = fut.exception()
            if err is not None:
                if failure is None:
                    failure = JobFailed(job, err)
                    failure.__cause__ = err
                continue
            result, wall = fut.result()
            on_done(job, result, wall)

    try:
        refill()
        while running:
            done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            collect(done)
            if failure is not None:
                break
            refill()
        if running:  # after a failure: let the running jobs finish and keep them
            for fut in running:
                fut.cancel()
            collect(set(cf.wait(running).done))
    except KeyboardInterrupt:
        for fut in running:
            fut.cancel()
        try:
            collect(set(cf.wait(running).done))
        finally:
            pool.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    if failure is not None:
        raise failure
