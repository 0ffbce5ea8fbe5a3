"""Thread -> SimPy handoff: the only place I/O threads meet the mission's SimPy loop.

Device drivers block on sockets and serial ports in their own threads. They never touch
SimPy objects; they ``post`` a callable into a thread-safe queue, and a SimPy process
(``Bridge._drain``) runs the queued callables inside the loop every ``poll_wall_s`` of
wall time. A device call that needs an answer uses ``Bridge.call``: the blocking work
runs on the device's ``Worker`` thread while a SimPy timeout races it, so the event the
controller waits on always ends, with the result, the device's exception, or
``DeviceTimeout``; a dead device can stall its own worker but never the mission.

Times: everything the controller sees is environment (simulated) seconds. In a
``simpy.rt.RealtimeEnvironment`` with ``factor`` F, one env second takes F wall seconds
(F = 1 on the boat; F = 0.02 runs hardware-in-the-loop 50 times faster).
"""

from __future__ import annotations

import queue
import threading
import time
from typing import Any, Callable

import simpy
import simpy.rt

from .errors import DeviceTimeout


# Wall-clock floors of device timeouts. A 2-core machine running a test suite beside other
# work stalls a thread for a few hundred ms now and then: at a HIL time factor of 0.02 that
# is tens of env seconds, so a floor below it turns load into false device failures.
CALL_WALL_S = 1.0  # a device call's answer
LIVENESS_WALL_S = 2.0  # a stream or heartbeat declared silent, a fix declared stale


def realtime_env(factor: float = 1.0, initial_time: float = 0.0) -> simpy.rt.RealtimeEnvironment:
    """The wall-clock environment of a hardware run (``strict=False``: a slow step is
    late, not an error)."""
    if factor <= 0:
        raise ValueError("the time factor must be positive")
    return simpy.rt.RealtimeEnvironment(initial_time=initial_time, factor=factor, strict=False)


class Worker:
    """One daemon thread running one device's blocking jobs in order (serial ports and
    vendor SDKs are not thread-safe). A job stuck on a dead device blocks only this
    worker; its callers get timeouts from ``Bridge.call``."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._loop, name=f"worker-{name}", daemon=True)
        self._thread.start()

    def submit(self, job: Callable[[], None]) -> None:
        self._jobs.put(job)

    def _loop(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            job()

    def close(self) -> None:
        self._jobs.put(None)


class Bridge:
    """The thread-safe queue between I/O threads and the SimPy loop of ``env``."""

    def __init__(self, env: simpy.Environment, poll_wall_s: float = 0.002) -> None:
        self.env = env
        self.factor = float(getattr(env, "factor", 1.0))
        self.poll_s = poll_wall_s / self.factor  # env seconds between drains
        self._unix_minus_mono = time.time() - time.monotonic()  # UNIX epoch - monotonic clock, s
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._closed = False
        self._workers: list[Worker] = []
        self._closers: list[Callable[[], None]] = []
        env.process(self._drain())

    # -- clocks ------------------------------------------------------------------------
    def resync(self) -> None:
        """Map ``env.now`` to the wall clock's now: the time the loop was blocked (a
        bring-up, imports) is not raced through afterwards. ``simpy``'s own ``sync`` resets
        only the wall side, so the env would then wait out the time already run."""
        if hasattr(self.env, "real_start"):
            self.env.env_start, self.env.real_start = self.env.now, time.monotonic()

    def wall_now_env(self) -> float:
        """Env time now by the wall clock (may run ahead of ``env.now`` between events)."""
        env = self.env
        start = getattr(env, "real_start", None)
        if start is None:
            return float(env.now)
        return env.env_start + (time.monotonic() - start) / self.factor

    def env_time_of_unix(self, t_unix_s: float) -> float:
        """Env time of a UNIX-epoch timestamp (a device's own wall-clock stamp). A fixed
        mapping (no clock read): reading the two clocks one after the other would put a
        thread's preemption between them, 1 ms of it 50 env ms at a time factor of 0.02."""
        start = getattr(self.env, "real_start", None)
        if start is None:
            return float(self.env.now) - (time.time() - t_unix_s) / self.factor
        return self.env.env_start + (t_unix_s - self._unix_minus_mono - start) / self.factor

    def unix_of_env_time(self, t_env_s: float) -> float:
        start = getattr(self.env, "real_start", None)
        if start is None:
            return time.time() - (float(self.env.now) - t_env_s) * self.factor
        return start + (t_env_s - self.env.env_start) * self.factor + self._unix_minus_mono

    def env_seconds(self, wall_s: float) -> float:
        """Env seconds that ``wall_s`` wall seconds amount to."""
        return wall_s / self.factor

    def timeout_s(self, env_s: float, min_wall_s: float = CALL_WALL_S) -> float:
        """A device timeout in env seconds, never shorter than ``min_wall_s`` of wall time:
        serial and network latencies, and a busy machine's scheduling stalls, do not shrink
        with a small time factor (only HIL runs faster than real time feel the floor)."""
        return max(env_s, min_wall_s / self.factor)

    # -- handoff -----------------------------------------------------------------------
    def post(self, fn: Callable[..., Any], *args: Any) -> None:
        """Run ``fn(*args)`` inside the SimPy loop at its next drain. Thread-safe."""
        self._inbox.put((fn, args))

    def drain_now(self) -> int:
        """Run everything queued so far (called by the drain process). Returns the count."""
        n = 0
        while True:
            try:
                fn, args = self._inbox.get_nowait()
            except queue.Empty:
                return n
            fn(*args)
            n += 1

    def _drain(self):
        while not self._closed:
            yield self.env.timeout(self.poll_s)
            self.drain_now()

    def worker(self, name: str) -> Worker:
        w = Worker(name)
        self._workers.append(w)
        return w

    def call(self, worker: Worker, fn: Callable[..., Any], *args: Any, timeout_s: float, what: str) -> simpy.Event:
        """Run ``fn(*args)`` on ``worker``; the event succeeds with its return value, fails
        with the exception it raised, or fails with ``DeviceTimeout`` after ``timeout_s``
        env seconds (at least ``CALL_WALL_S`` of wall time), whichever comes first (a late answer is dropped). The event is
        pre-defused: a failure nobody waits for is not fatal to the run."""
        ev = self.env.event()
        ev.defused = True

        def deliver(ok: bool, value: Any) -> None:
            if ev.triggered:
                return
            if ok:
                ev.succeed(value)
            else:
                ev.fail(value)

        def job() -> None:
            try:
                value, ok = fn(*args), True
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                value, ok = exc, False
            self.post(deliver, ok, value)

        worker.submit(job)
        timeout_s = self.timeout_s(timeout_s)
        timer = self.env.timeout(timeout_s)
        timer.callbacks.append(
            lambda _e: deliver(False, DeviceTimeout(f"{what}: no answer within {timeout_s:g} s"))
        )
        return ev

    def on_close(self, fn: Callable[[], None]) -> None:
        self._closers.append(fn)

    def close(self) -> None:
        """Stop the drain process at its next turn, close devices and workers."""
        self._closed = True
        for fn in reversed(self._closers):
            try:
                fn()
            except Exception:  # noqa: BLE001 - closing is best effort
                pass
        for w in self._workers:
            w.close()
