"""Independent jobs on Ray: benchmark episodes and training runs on one machine or a cluster.

``--executor ray`` (the ``cluster`` extra) runs what the process pool would run, as Ray work:
on a local Ray started for the run (``ray.init(num_cpus=--workers)``, stopped after it), or on a
running cluster given by ``--address HOST:PORT`` (see docs/cluster.md), or on the Ray this
process has already joined (the tests' shared one). Episodes go to a small pool of Ray actors,
one per CPU: each actor is one long-lived worker process, so the worlds it has built stay in its
scenario cache (:func:`trax_gym.envs.trax_env.resolve_scenario`) for the next episode of the same
scenario, as a process-pool worker's do. Each actor keeps two calls queued, so it never waits for
the driver between episodes. Results come back to the driver in the order they finish, and the
driver writes them (the records file is only ever written by one process). Training runs, long
and few, go one Ray task each (:func:`tasks`), as many at once as the cluster has CPUs for.

The functions run are the ones the process pool runs (:func:`trax_gym.benchmark.runner._job`,
:func:`trax_gym.rl.train.train`), imported by name in the workers: every node needs the same
trax-gym installed, and scenario files given by path must be readable at that path on every node.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable, Generator
from typing import Any

from trax_gym.extras import require

EXECUTORS = ("pool", "ray")
"""``--executor`` values: the local process pool (the default) or Ray."""

LOCAL_OBJECT_STORE = 256 * 2**20
"""Object store of a local Ray [bytes]: records are small, and Ray's default (30 % of RAM) would
take memory from the episodes."""


class WorkerLost(RuntimeError):
    """A Ray worker (or its node) died and Ray could not run its call elsewhere."""


class Session:
    """This process joined to Ray for one run; :meth:`close` leaves Ray as it was found.

    ``address`` None starts a local Ray with ``cpus`` CPUs, unless this process has joined one
    already (then that one is used, and left running); otherwise it joins the cluster at
    ``address`` (``HOST:PORT`` of its head, or ``auto`` for the one ``ray start`` began here).
    Raises :class:`~trax_gym.extras.MissingExtra` when Ray is not installed and
    :class:`ValueError` when the cluster cannot be reached.
    """

    def __init__(self, address: str | None, cpus: int, feature: str):
        require("cluster", feature)
        import ray

        self.ray = ray
        self.started = False
        if ray.is_initialized():
            return
        options: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,  # workers' chatter would break the progress bar
            "logging_level": logging.WARNING,
        }
        if address:
            _check_reachable(address)
        try:
            if address:
                ray.init(address=address, **options)
            else:
                ray.init(
                    address="local",
                    num_cpus=cpus,
                    object_store_memory=LOCAL_OBJECT_STORE,
                    **options,
                )
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = f"the Ray cluster at {address}" if address else "a local Ray"
            raise ValueError(f"--address {address}: cannot join {where} ({exc})") from None
        self.started = True

    def cpus(self) -> int:
        """CPUs of the cluster (all nodes together; at least 1)."""
        return max(1, int(self.ray.cluster_resources().get("CPU", 1)))

    def nodes(self) -> int:
        """Live nodes of the cluster."""
        return sum(1 for n in self.ray.nodes() if n.get("Alive"))

    def close(self) -> None:
        if self.started:
            self.started = False
            # a cluster already gone is fine (Ctrl-C reaches a local raylet too)
            with contextlib.suppress(Exception):
                self.ray.shutdown()


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """Raise ValueError unless something answers at ``HOST:PORT`` (Ray itself would retry for
    minutes before it gives up); ``auto`` and ``ray://`` addresses are left to Ray."""
    import socket

    if address == "auto" or "://" in address:
        return
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ValueError(f"--address {address}: expected HOST:PORT of a Ray head (or auto)")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ValueError(
            f"--address {address}: no Ray head answers there ({exc.strerror or exc}); start one "
            "with ray start --head (docs/cluster.md)"
        ) from None


class _Worker:
    """One Ray actor: a long-lived worker process that runs calls one after another."""

    def call(self, fn: Callable[..., Any], args: tuple) -> Any:
        return fn(*args)


def unordered(
    session: Session,
    fn: Callable[..., Any],
    calls: list[tuple],
    workers: int,
    *,
    queued: int = 2,
) -> Generator[Any, None, None]:
    """``fn(*args)`` for each of ``calls`` on ``workers`` actors (at most the cluster's CPUs),
    yielding the results as they finish; each actor holds up to ``queued`` calls. Closing the
    iterator (or an error in it) kills the actors, and with them any call still running.
    Raises :class:`WorkerLost` when an actor dies beyond Ray's restarts."""
    ray = session.ray
    if not calls:
        return
    size = max(1, min(workers, session.cpus(), len(calls)))
    remote = ray.remote(num_cpus=1, max_restarts=2, max_task_retries=2)(_Worker)
    actors = [remote.remote() for _ in range(size)]
    pending = list(reversed(calls))  # popped from the end: in the given order
    running: dict[Any, Any] = {}

    def feed(actor) -> None:
        if pending:
            running[actor.call.remote(fn, pending.pop())] = actor

    try:
        for _ in range(queued):
            for actor in actors:
                feed(actor)
        while running:
            (ref,), _ = ray.wait(list(running), num_returns=1)
            actor = running.pop(ref)
            try:
                result = ray.get(ref)
            except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError) as exc:
                raise WorkerLost(_reason(exc)) from None
            feed(actor)
            yield result
    finally:
        for ref in running:  # no retry of what was queued, then the workers themselves
            with contextlib.suppress(Exception):
                ray.cancel(ref)
        for actor in actors:
            with contextlib.suppress(Exception):  # the cluster or the actor is gone already
                ray.kill(actor)


def tasks(
    session: Session, fn: Callable[..., Any], calls: list[tuple], cpus: int = 1
) -> Generator[tuple[int, Any], None, None]:
    """``fn(*args)`` for each of ``calls`` as one Ray task each, ``cpus`` CPUs apiece (Ray starts
    as many at once as the cluster has room for), yielding (place in ``calls``, result) as they
    finish. An exception in a call is raised here, as the call raised it; closing the iterator
    cancels what has not finished."""
    ray = session.ray
    remote = ray.remote(num_cpus=cpus, max_retries=0)(_call)
    refs = {remote.remote(fn, args): k for k, args in enumerate(calls)}
    try:
        while refs:
            (ref,), _ = ray.wait(list(refs), num_returns=1)
            k = refs.pop(ref)
            try:
                result = ray.get(ref)
            except ray.exceptions.RayTaskError as exc:
                raise exc.as_instanceof_cause() from None
            except (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError) as exc:
                raise WorkerLost(_reason(exc)) from None
            yield k, result
    finally:
        for ref in refs:
            with contextlib.suppress(Exception):  # finished meanwhile, or the cluster is gone
                ray.cancel(ref, force=True)


def _reason(exc: BaseException) -> str:
    """Ray's account of a lost worker in one line: its first line and, where the cause is at the
    end (an error in the worker's start, e.g. trax-gym missing on a node), its last."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    if not lines:
        return type(exc).__name__
    return lines[0] if len(lines) == 1 else f"{lines[0]} … {lines[-1]}"


def _call(fn: Callable[..., Any], args: tuple) -> Any:
    return fn(*args)
