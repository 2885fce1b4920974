"""granchan.batch.executor: tasks in this process, on local processes and on a Dask cluster."""

import os

import pytest

from granchan.errors import ConfigError, SimulationError
from granchan.batch.executor import (DaskExecutor, ProcessExecutor, SerialExecutor, call_task,
                               make_executor)


def square(x):
    if x == 3:
        raise SimulationError("three went unstable")
    if x == 5:
        raise ValueError("five is a bug")
    return x * x


def tiny_run(_):
    """A 3-bead run; reports the process and how often the RK4 kernel was compiled in it."""
    from granchan.model.config import load_config
    from granchan.kernels import rk4
    from granchan.simulation import simulate

    result = simulate(load_config(text='[geometry]\nkind = "hex-channel"\nbeads = 3\n'
                                       '[solver]\ndt = 1e-7\nduration = 1e-5'))
    return os.getpid(), len(rk4.integrate.signatures), result.steps


def check_squares(outcomes, count=7):
    outcomes = sorted(outcomes, key=lambda o: o.index)
    assert [o.index for o in outcomes] == list(range(count))
    for outcome in outcomes:
        if outcome.index == 3:
            assert (outcome.error, outcome.exit_code) == ("three went unstable", 3)
        elif outcome.index == 5:
            assert (outcome.error, outcome.exit_code) == ("ValueError: five is a bug", 1)
        else:
            assert outcome.ok and outcome.value == outcome.index ** 2


def test_call_task_captures_errors_but_not_interrupts():
    assert call_task(square, 0, 4).value == 16
    assert call_task(square, 1, 3).exit_code == 3

    def interrupted(_):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        call_task(interrupted, 0, None)


def test_serial_executor_runs_in_order_and_fails_tasks_alone():
    with SerialExecutor() as executor:
        outcomes = list(executor.map(square, range(7)))
    assert [o.index for o in outcomes] == list(range(7))
    check_squares(outcomes)


def test_process_executor_gives_the_same_outcomes_and_reuses_its_workers():
    with ProcessExecutor(workers=2) as executor:
        check_squares(executor.map(square, range(7)))
        runs = [o.value for o in executor.map(tiny_run, range(6))]
    pids = {pid for pid, _, _ in runs}
    assert 1 <= len(pids) <= 2 and os.getpid() not in pids
    # each worker compiled (or loaded) the kernel once and reused it for later tasks
    assert all(signatures == 1 for _, signatures, _ in runs)
    assert all(steps == 100 for _, _, steps in runs)


def test_make_executor_checks_its_arguments():
    assert isinstance(make_executor(workers=1), SerialExecutor)
    assert isinstance(make_executor(workers=3), ProcessExecutor)
    with pytest.raises(ConfigError, match="--workers: expected a whole number >= 1, got 0"):
        make_executor(workers=0)
    with pytest.raises(ConfigError, match="--workers: not used with --scheduler"):
        make_executor(workers=2, scheduler="tcp://127.0.0.1:1")


def test_unreachable_scheduler_is_a_one_line_error():
    pytest.importorskip("dask.distributed")
    with pytest.raises(ConfigError, match="--scheduler tcp://127.0.0.1:9: cannot connect"):
        DaskExecutor("tcp://127.0.0.1:9", timeout=1.0)


def test_dask_executor_on_a_local_cluster():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        with DaskExecutor(cluster.scheduler_address) as executor:
            check_squares(executor.map(square, range(7)))


def dies_once(item):
    """Kill this worker (as kill -9 or the out-of-memory killer would) the first time
    ``item`` = (value, marker folder, always) runs; then return value squared."""
    import signal
    from pathlib import Path

    value, folder, always = item
    marker = Path(folder) / f"died-{value}"
    if always or not marker.exists():
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return value * value


def test_a_killed_worker_costs_only_its_own_task(tmp_path):
    items = [(k, str(tmp_path), False) for k in range(4)]
    items[1] = (1, str(tmp_path), True)  # dies every time: failed after one retry
    (tmp_path / "died-0").touch()        # only 2 dies (once), then succeeds on a fresh worker
    (tmp_path / "died-3").touch()
    with ProcessExecutor(2) as executor:
        outcomes = sorted(executor.map(dies_once, items), key=lambda o: o.index)
    assert [o.index for o in outcomes] == [0, 1, 2, 3]
    assert [o.value for o in outcomes if o.ok] == [0, 4, 9]
    assert not outcomes[1].ok and "worker process died" in outcomes[1].error
    assert "2 times" in outcomes[1].error


def test_processes_spawned_in_the_block_start_with_sigint_ignored():
    """A Ctrl-C while a spawned worker still imports must not reach Python's default
    handler there (it printed a KeyboardInterrupt traceback); the parent's handler is
    back after the block."""
    import multiprocessing
    import signal

    from granchan.batch.executor import sigint_ignored_in_children

    before = signal.getsignal(signal.SIGINT)
    context = multiprocessing.get_context("spawn")
    with sigint_ignored_in_children():
        pool = context.Pool(1)
    with pool:
        assert pool.apply(signal.getsignal, (signal.SIGINT,)) == signal.SIG_IGN
    assert signal.getsignal(signal.SIGINT) is before
    with context.Pool(1) as plain:  # without the block: Python's KeyboardInterrupt handler
        assert plain.apply(signal.getsignal, (signal.SIGINT,)) == signal.default_int_handler


def pid(_):
    return os.getpid()


def test_process_executor_keeps_its_workers_between_maps_until_closed():
    """The same worker processes serve one map after another (the run cache asks several
    times per report, a fit once per batch); close() ends them."""
    executor = ProcessExecutor(workers=2)
    first = {o.value for o in executor.map(pid, range(6))}
    second = {o.value for o in executor.map(pid, range(6))}
    processes = [w.process for w in executor._live]
    assert second <= first and len(first) <= 2
    executor.close()
    assert not executor._live and not any(p.is_alive() for p in processes)


def test_a_workers_sigterm_exit_raised_inside_a_callback_exits_without_a_traceback():
    """A worker's SIGTERM unwinds as SystemExit; landing in a weakref callback (where Python
    prints "Exception ignored in ..." and a traceback instead of raising: seen in a sweep's
    Ctrl-C test under load), the worker's unraisable hook exits with the signal's code."""
    import subprocess
    import sys

    code = "\n".join([
        "import gc, sys, weakref",
        "from granchan.batch.worker_signals import _exit_if_unraisable_exit",
        "sys.unraisablehook = _exit_if_unraisable_exit",
        "class A: pass",
        "def callback(ref): raise SystemExit(143)",
        "a = A(); r = weakref.ref(a, callback)",
        "del a; gc.collect()",
        "print('not reached')"])
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert (done.returncode, done.stdout, done.stderr) == (143, "", "")
