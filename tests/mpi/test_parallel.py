"""Dynamic task sharing over all ranks: each task once, largest first, stops, exact arrays."""

import time

import numpy as np

from packbed.parallel import TaskResult, run_tasks


def _arrays(task: int) -> dict:
    return {"profile": np.arange(task, dtype=np.float64) / 3.0,
            "counts": np.full((2, 3), task, dtype=np.int16),
            "bulk": np.float64(task) / 7.0,
            "window": np.eye(3)[:, :2] * task}


def test_every_task_runs_once_and_its_arrays_arrive_bit_exact_on_rank_0(ctx):
    costs = [int(c) for c in np.random.default_rng(0).integers(1, 100, 23)]
    ran_here = []

    def compute(task, poll):
        ran_here.append(task)
        poll()
        return TaskResult(meta={"task": task, "rank": ctx.rank}, arrays=_arrays(task), work=task)

    out = run_tasks(ctx, costs, compute)
    everyone = ctx.gather(ran_here)
    assert not out.stopped
    if not ctx.is_root:
        assert out.results == {}
        return
    assert sorted(t for tasks in everyone for t in tasks) == list(range(23))
    assert sorted(out.results) == list(range(23))
    for task, result in out.results.items():
        assert result.meta["task"] == task
        assert result.work == task
        expected = _arrays(task)
        assert result.arrays.keys() == expected.keys()
        for name, value in expected.items():
            got = result.arrays[name]
            assert got.dtype == np.asarray(value).dtype
            assert got.shape == np.shape(value)
            assert got.tobytes() == np.asarray(value).tobytes()
    assert [t.tasks for t in out.timings] == [len(tasks) for tasks in everyone]


def test_largest_tasks_are_handed_out_first_and_every_rank_computes(ctx):
    costs = [1, 5, 3, 9, 7, 2, 8, 4, 6, 0] * 2
    order = sorted(range(len(costs)), key=lambda i: (-costs[i], i))
    ran_here = []

    def compute(task, poll):
        time.sleep(0.2 if not ran_here else 0.01)  # every rank gets its first task at once
        ran_here.append(task)
        return TaskResult(meta={}, arrays={})

    out = run_tasks(ctx, costs, compute)
    everyone = ctx.gather(ran_here)
    if ctx.is_root:
        assert all(everyone), "a rank got no task"
        assert sorted(tasks[0] for tasks in everyone) == sorted(order[:ctx.size])
        for tasks in everyone:  # each rank's own sequence follows the hand-out order
            assert tasks == sorted(tasks, key=order.index)
        if ctx.size == 1:
            assert everyone[0] == order
        assert sum(t.busy for t in out.timings) > 0.2 * ctx.size


def test_a_stop_requested_on_one_rank_stops_every_rank(ctx):
    last = ctx.size - 1
    n = 10 * ctx.size + 5
    ran_here = []

    def compute(task, poll):
        time.sleep(0.01)
        ran_here.append(task)
        return TaskResult(meta={}, arrays={"x": np.array([task])})

    out = run_tasks(ctx, [1] * n, compute,
                    stop_requested=lambda: ctx.rank == last and len(ran_here) >= 2)
    assert out.stopped  # on every rank
    if ctx.rank == last:
        assert len(ran_here) == 2
    everyone = ctx.gather(ran_here)
    if ctx.is_root:
        done = sorted(t for tasks in everyone for t in tasks)
        assert sorted(out.results) == done
        assert len(done) < n
        assert len(set(done)) == len(done)


def test_progress_counters_cover_all_ranks(ctx):
    seen = []
    out = run_tasks(ctx, [3] * 8, lambda task, poll: TaskResult({}, {}, work=10),
                    on_progress=lambda done, work, cost: seen.append((done, work, cost)))
    if ctx.is_root:
        assert seen[-1] == (8, 80, 24)
        assert sum(t.tasks for t in out.timings) == 8
    else:
        assert seen == []
