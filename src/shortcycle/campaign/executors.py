"""Where the runs of a campaign execute: in this process, on a local process pool, or on
a Ray cluster (the optional extra ``cluster``: ``pip install "shortcycle[cluster]"``).

Every executor takes tasks with :meth:`submit` and hands back finished ones, in the
order they finish, with :meth:`wait`; the campaign decides what to submit next from
what finished (a bisection's next value depends on the last outcome).

Ray: ``--ray local`` starts a Ray instance on this machine for the campaign and stops it
after; ``--ray ADDRESS`` joins a running cluster (``ray start --head`` on one machine,
``ray start --address HEAD:6379`` on the others). Every node needs shortcycle installed,
the same version as the driver (checked before the first run), with the robot's URDF
and a robot file at the same path (built-in robots need nothing more).
"""

from __future__ import annotations

import functools
import multiprocessing
import os
import traceback
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures
from pathlib import Path
from typing import Any, Protocol

from shortcycle.exceptions import InputError

#: A function of one task returning its row's metrics (``run.run_one`` but in tests).
RunFunction = Callable[[Any], dict[str, Any]]
#: Keys every executor adds to a result: the error of a run that raised (its metrics are
#: then missing), and the version of shortcycle that ran it.
ERROR, VERSION = "error", "version"


def guarded(run: RunFunction, task: Any) -> dict[str, Any]:
    """``run(task)`` with the version that ran it; a run that raises gives its error, on
    one line with where it was raised, instead of its metrics (the campaign keeps the
    other runs and stops; an exception crossing a process would end it on the spot)."""
    from shortcycle import __version__

    try:
        result = run(task)
    except Exception as exc:  # a run's own failure, whatever it is: reported by the campaign
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return {ERROR: f"{type(exc).__name__}: {exc} ({Path(where.filename).name}:{where.lineno})"}
    return {**result, VERSION: __version__}


class Executor(Protocol):
    """Runs tasks; ``capacity`` of them at a time."""

    capacity: int

    def submit(self, tag: Any, task: Any) -> None:
        """Start ``task``; ``tag`` comes back with its result."""

    def wait(self) -> tuple[Any, dict[str, Any]]:
        """The tag and the result of a finished task (blocks until one finishes): its
        metrics and :data:`VERSION`, or :data:`ERROR` if it raised (:func:`guarded`)."""

    def close(self) -> None:
        """Stop the workers (running tasks are abandoned)."""


class SerialExecutor:
    """Runs each task in this process when it is waited for (one worker, no pickling)."""

    capacity = 1

    def __init__(self, run: RunFunction) -> None:
        self._run = functools.partial(guarded, run)
        self._queue: list[tuple[Any, Any]] = []

    def submit(self, tag: Any, task: Any) -> None:
        self._queue.append((tag, task))

    def wait(self) -> tuple[Any, dict[str, Any]]:
        tag, task = self._queue.pop(0)
        return tag, self._run(task)

    def close(self) -> None:
        self._queue.clear()


class PoolExecutor:
    """A local process pool of ``workers`` processes."""

    def __init__(self, run: RunFunction, workers: int) -> None:
        self.capacity = workers
        self._run = functools.partial(guarded, run)
        self._children_before = set(multiprocessing.active_children())  # not the pool's
        self._pool = ProcessPoolExecutor(max_workers=workers)
        self._pending: dict[Future[dict[str, Any]], Any] = {}

    def submit(self, tag: Any, task: Any) -> None:
        self._pending[self._pool.submit(self._run, task)] = tag

    def wait(self) -> tuple[Any, dict[str, Any]]:
        done, _ = wait_futures(self._pending, return_when=FIRST_COMPLETED)
        # the runs that finished first: a broken pool fails every run still pending with them
        future = min(done, key=lambda f: f.exception() is not None)
        tag = self._pending.pop(future)
        exc = future.exception()
        if exc is not None:  # the pool's, not the run's (guarded): a worker process died
            lost = "a worker process of the pool died and took the runs under way with it"
            return tag, {ERROR: f"{type(exc).__name__}: {lost} (which run it was is not known)"}
        return tag, future.result()

    def close(self) -> None:
        abandoned = any(not f.done() for f in self._pending)
        self._pool.shutdown(wait=False, cancel_futures=True)
        if abandoned:  # interrupted: the runs under way are not waited for (a second Ctrl-C
            # during that wait left the campaign hanging): the children started since the pool
            children = [c for c in multiprocessing.active_children() if c not in self._children_before]
            for child in children:
                child.terminate()
            for child in children:
                child.join(timeout=1.0)
                if child.is_alive():  # caught in its start-up, where SIGTERM is held back
                    child.kill()
                    child.join(timeout=1.0)
        self._pending.clear()


class RayExecutor:
    """Tasks on Ray: a local instance (``address="local"``) or a running cluster."""

    def __init__(self, run: RunFunction, address: str, workers: int | None) -> None:
        ray = import_ray()
        import logging

        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            kwargs: dict[str, Any] = {
                "include_dashboard": False,
                "log_to_driver": False,
                "logging_level": logging.WARNING,
                "configure_logging": True,
            }
            if address == "local":
                kwargs["num_cpus"] = workers or os.cpu_count() or 1
            else:
                kwargs["address"] = address
            try:
                ray.init(**kwargs)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise InputError("--ray", f"cannot reach a Ray cluster at {address!r}: {exc}") from None
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.capacity = max(1, min(workers or cpus, cpus))
        self._run = run
        self._remote = ray.remote(num_cpus=1)(guarded)  # Ray takes functions, not partials
        self._check_version()
        self._pending: dict[Any, Any] = {}

    def _check_version(self) -> None:
        """Refuse a cluster whose nodes run another shortcycle than the driver."""
        from shortcycle import __version__

        remote = self._ray.get(self._ray.remote(num_cpus=0)(_version).remote())
        if remote != __version__:
            raise InputError(
                "--ray", f"the cluster runs shortcycle {remote}, this machine {__version__}: install the same"
            )

    def submit(self, tag: Any, task: Any) -> None:
        self._pending[self._remote.remote(self._run, task)] = tag

    def wait(self) -> tuple[Any, dict[str, Any]]:
        (ref,), _ = self._ray.wait(list(self._pending), num_returns=1)
        tag = self._pending.pop(ref)
        try:
            return tag, self._ray.get(ref)
        except self._ray.exceptions.RayError as exc:  # Ray's, not the run's (guarded): a worker
            # or node died, or ran out of memory; that run fails, the others go on (as on the pool)
            return tag, {ERROR: f"{type(exc).__name__}: {_first_line(exc)}"}

    def close(self) -> None:
        for ref in self._pending:
            self._ray.cancel(ref, force=True)
        self._pending.clear()
        if self._started:
            self._ray.shutdown()


def _first_line(exc: BaseException) -> str:
    """The first line of an exception's message (Ray's run over many lines)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else "no message"


def _version() -> str:
    from shortcycle import __version__

    return __version__


def import_ray() -> Any:
    """The ``ray`` module, or an InputError naming ``--ray`` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise InputError(
            "--ray", 'Ray is not installed: pip install "shortcycle[cluster]" (or pip install ray)'
        ) from None
    return ray


#: Seconds to wait for a Ray cluster's address to answer before refusing it.
REACH_TIMEOUT = 3.0


def check_ray_address(address: str) -> None:
    """Refuse, naming ``--ray``, an address that is not ``local``, ``auto`` or a reachable
    ``[ray://]HOST:PORT`` (Ray itself would retry for minutes)."""
    import socket

    if address in ("local", "auto"):
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError("--ray", f"must be 'local', 'auto' or HOST:PORT, got {address!r}")
    try:
        with socket.create_connection((host, int(port)), timeout=REACH_TIMEOUT):
            pass
    except OSError as exc:
        raise InputError("--ray", f"nothing answers at {host}:{port} ({exc.strerror or exc})") from None


def make_executor(run: RunFunction, workers: int | None, ray: str | None) -> Executor:
    """The executor of ``--workers`` and ``--ray``: Ray if ``ray`` is given, else a pool of
    ``workers`` processes (default: one per core), or this process for one worker."""
    if ray is not None:
        return RayExecutor(run, ray, workers)
    count = workers or os.cpu_count() or 1
    return SerialExecutor(run) if count == 1 else PoolExecutor(run, count)
