"""A local worker process's signals (granchan.batch.executor's ProcessExecutor).

Ctrl-C reaches the whole process group: the parent handles it and stops its
workers with SIGTERM, which each worker turns into SystemExit, so that a task
being written unwinds (``runfile.write_run`` deletes its temporary file).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager


@contextmanager
def sigint_ignored_in_children():
    """Processes spawned inside this block start with SIGINT ignored.

    An ignored signal stays ignored across exec, and Python then installs no
    KeyboardInterrupt handler, so a Ctrl-C that reaches the process group
    while a spawned worker is still starting (importing granchan and Numba,
    before its initializer runs) cannot print a traceback from it. The
    parent ignores SIGINT only while it starts the processes (main thread
    only: elsewhere signals cannot be set, and nothing is changed).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def worker_start(warm_up):
    """Initializer of a local worker process: signals, then the caller's warm-up."""
    # Ctrl-C reaches the whole process group: the parent handles it and
    # stops the workers with SIGTERM, which unwinds as SystemExit.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_on_term)
    sys.unraisablehook = _exit_if_unraisable_exit
    if warm_up is not None:
        warm_up()


def _exit_if_unraisable_exit(info) -> None:
    """A SIGTERM's SystemExit raised where Python cannot raise it (a weakref callback, a
    __del__, an atexit callback: "Exception ignored in ..." and a traceback on the
    terminal, seen under load): the worker exits at once, as the signal asked."""
    if isinstance(info.exc_value, SystemExit):
        code = info.exc_value.code
        os._exit(code if isinstance(code, int) else 1)
    sys.__unraisablehook__(info)


def _exit_on_term(signum, frame):
    # The first SIGTERM unwinds the worker; a second one (the group's SIGTERM, then the
    # parent's terminate()) must not raise again inside the exit's own atexit callbacks,
    # which prints "Exception ignored in atexit callback" and a traceback on the terminal
    # (seen under load). The parent kills a worker that is not gone after its grace.
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    raise SystemExit(128 + signum)
