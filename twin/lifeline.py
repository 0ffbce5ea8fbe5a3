"""Child processes that die with their parent, even when the parent is killed with ``kill -9``.

A process killed with SIGKILL runs no cleanup, so its children must notice on their own:

- ``die_with_parent(parent_pid)`` runs in a child (a pool worker's initializer): on Linux
  it asks the kernel for SIGKILL when the parent exits (``prctl(PR_SET_PDEATHSIG)``),
  and everywhere a daemon thread checks twice a second that the parent is still there
  (``os.getppid()`` changes when it is gone), covering the race before ``prctl`` and
  systems without it.
- ``tied_popen(cmd)`` starts a program that must not outlive us. The parent-death signal
  does not survive a program that changes its credentials (gpsd started as root drops to
  its own user, and the kernel then clears the setting), so the program runs under this
  file as a small supervisor: the supervisor gets SIGTERM when we die, terminates the
  program (SIGKILL after ``GRACE_S``) and exits with its status. ``terminate()`` of the
  returned ``Popen`` stops both the same way.

Only the standard library: this file also runs as that supervisor script, by path.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

PR_SET_PDEATHSIG = 1  # linux/prctl.h
GRACE_S = 3.0  # a supervised program's time to exit after SIGTERM before SIGKILL
POLL_S = 0.5


def _prctl_pdeathsig(sig: int) -> bool:
    """Ask Linux to send ``sig`` to this process when its parent exits (False elsewhere)."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent_pid: int, on_gone) -> None:
    def loop() -> None:
        while os.getppid() == parent_pid:
            time.sleep(POLL_S)
        on_gone()

    threading.Thread(target=loop, name="lifeline", daemon=True).start()


def die_with_parent(parent_pid: int | None = None) -> None:
    """Make this process exit at once when ``parent_pid`` (default: the current parent) is gone.

    For a ``ProcessPoolExecutor`` worker pass the pid of the worker's direct parent (the
    forkserver for a forkserver pool, which itself exits when the pool's owner dies)."""
    parent = os.getppid() if parent_pid is None else int(parent_pid)
    _prctl_pdeathsig(signal.SIGKILL)
    if os.getppid() != parent:  # the parent was gone before prctl took effect
        os._exit(1)
    _watch_parent(parent, lambda: os._exit(1))


def pool_worker_init() -> None:
    """``ProcessPoolExecutor(initializer=...)``: the worker dies with the process that forked it."""
    die_with_parent(os.getppid())


def _child_setup() -> None:  # runs in the supervisor between fork and exec
    _prctl_pdeathsig(signal.SIGTERM)


def tied_popen(cmd: list[str], **kwargs) -> subprocess.Popen:
    """``subprocess.Popen(cmd, **kwargs)`` under a supervisor that stops ``cmd`` when this
    process exits, however it exits. ``returncode`` is ``cmd``'s; stdin/stdout/stderr go
    straight to ``cmd``."""
    sup = [sys.executable, "-I", os.path.abspath(__file__), str(os.getpid()), "--", *cmd]
    return subprocess.Popen(sup, preexec_fn=_child_setup, **kwargs)


def _supervise(parent_pid: int, cmd: list[str]) -> int:
    stopping = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopping.set())
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the parent decides
    if os.getppid() != parent_pid:
        return 1
    try:
        child = subprocess.Popen(cmd)
    except OSError as exc:
        print(f"lifeline: cannot start {cmd[0]}: {exc}", file=sys.stderr)
        return 127
    _watch_parent(parent_pid, stopping.set)
    while not stopping.wait(0.05):
        if child.poll() is not None:
            return child.returncode
    child.terminate()
    try:
        child.wait(GRACE_S)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()
    return 128 + signal.SIGTERM


if __name__ == "__main__":
    # python lifeline.py PARENT_PID -- CMD...
    sep = sys.argv.index("--")
    sys.exit(_supervise(int(sys.argv[1]), sys.argv[sep + 1:]))
