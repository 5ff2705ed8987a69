"""Worker pools that never outlive their run: every pool of graspdata comes from :func:`pool`.

A worker ignores SIGINT (the parent alone decides what Ctrl-C does), takes the default action
on SIGTERM, and dies with its parent: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` on Linux, and a
thread that waits on the parent's multiprocessing sentinel (or polls ``os.getppid()``). When
the ``with`` block is left by an exception (Ctrl-C included), queued tasks are cancelled and
the workers are terminated and reaped before the exception goes on, so no worker writes
after the caller has cleaned up.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import multiprocessing
import multiprocessing.connection
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import process as futures_process

_PR_SET_PDEATHSIG = 1
POLL_S = 0.5


def die_with_parent() -> None:
    """Make this worker end when the process that made it does (see the module docstring).

    Two watches, as a worker has two parents: the process it forked from (``prctl``; under
    the fork server that is the fork server) and the process that asked for it
    (``multiprocessing.parent_process()``, whose sentinel closes when it dies). The second is
    needed because the fork server outlives the run while any worker holds its keep-alive pipe.
    """
    parent = os.getppid()
    watched = False
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        watched = libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
        if watched and os.getppid() != parent:  # the parent died before prctl took effect
            os._exit(1)
    creator = multiprocessing.parent_process()
    if creator is not None and creator.sentinel is not None:
        sentinel = creator.sentinel

        def wait_creator() -> None:
            multiprocessing.connection.wait([sentinel])
            os._exit(1)

        threading.Thread(target=wait_creator, daemon=True, name="graspdata-creator").start()
    elif not watched:

        def poll_parent() -> None:
            while os.getppid() == parent:
                time.sleep(POLL_S)
            os._exit(1)

        threading.Thread(target=poll_parent, daemon=True, name="graspdata-parent").start()


def init_worker(initializer: Callable | None = None, *initargs) -> None:
    """Run in each worker first: signals and parent death as described above, then
    ``initializer(*initargs)``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent()
    if initializer is not None:
        initializer(*initargs)


def forkserver_context(preload: list[str]):
    """A multiprocessing context whose workers fork from a fork server that has imported the
    modules ``preload`` once (spawn where there is no fork server: Windows). Measured (OpenCV
    5.1): a child forked after the parent's OpenCV thread pool has run waits forever in
    ``cv2.setNumThreads`` on a lock it inherited; fork-server children are safe."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(preload)
    return ctx


def start_forkserver(preload: list[str]) -> None:
    """Start the fork server of :func:`forkserver_context` now, so that its imports (seconds,
    for albumentations) run beside the caller's own start-up; a no-op without fork servers."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        from multiprocessing import forkserver

        forkserver_context(preload)
        forkserver.ensure_running()


@contextlib.contextmanager
def pool(
    jobs: int, initializer: Callable | None = None, initargs: tuple = (), mp_context=None
) -> Iterator[ProcessPoolExecutor]:
    """A ProcessPoolExecutor of ``jobs`` workers set up by :func:`init_worker`."""
    ex = ProcessPoolExecutor(
        jobs,
        mp_context=mp_context,
        initializer=init_worker,
        initargs=(initializer, *initargs),
    )
    try:
        yield ex
    except BaseException:
        procs = list((getattr(ex, "_processes", None) or {}).values())
        ex.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            with contextlib.suppress(Exception):
                p.terminate()
        for p in procs:
            with contextlib.suppress(Exception):
                p.join(timeout=5)
        # Let the pool's manager thread (which sees the dead workers) close its wake-up pipe
        # before the interpreter's exit hook writes to it: CPython 3.11 races the two, and the
        # loser prints a "Bad file descriptor" traceback after the one-line error.
        manager = getattr(ex, "_executor_manager_thread", None)
        if manager is not None:
            manager.join(timeout=5)
            # The workers are gone: nothing is left for the exit hook to wake.
            wakeups = getattr(futures_process, "_threads_wakeups", None)
            if wakeups is not None:
                wakeups.pop(manager, None)
        raise
    ex.shutdown(wait=True)
