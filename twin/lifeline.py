"""Child processes that die with their parent, even when the parent is killed with ``kill -9``.

A process killed with SIGKILL runs no cleanup, so its children must notice on their own:

- ``die_with_parent()`` runs in a child (the sweep's forkserver): on Linux it asks the
  kernel for SIGKILL when the parent exits (``prctl(PR_SET_PDEATHSIG)``), and everywhere
  a daemon thread checks twice a second that the parent is still there (``os.getppid()``
  changes when it is gone), covering the race before ``prctl`` and systems without it.
  ``pool_worker_init(owner_pid)``, a pool worker's initializer, does the same and also
  watches the pool's owner (a worker of a forkserver is not the owner's child, and a
  worker whose owner died before the initializer ran would otherwise watch init).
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


def _watch(gone, then=lambda: os._exit(1)) -> None:
    """A daemon thread calling ``then()`` once ``gone()`` is true (checked every ``POLL_S``)."""

    def loop() -> None:
        while not gone():
            time.sleep(POLL_S)
        then()

    threading.Thread(target=loop, name="lifeline", daemon=True).start()


def _running(pid: int) -> bool:
    """True while ``pid`` exists and is not a zombie."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return True


def die_with_parent(parent_pid: int | None = None) -> None:
    """Make this process exit at once when ``parent_pid`` (default: the current parent) is gone."""
    parent = os.getppid() if parent_pid is None else int(parent_pid)
    _prctl_pdeathsig(signal.SIGKILL)

    def gone() -> bool:
        return os.getppid() != parent

    if gone():  # the parent was gone before prctl took effect
        os._exit(1)
    _watch(gone)


def pool_worker_init(owner_pid: int) -> None:
    """``ProcessPoolExecutor(initializer=pool_worker_init, initargs=(os.getpid(),))``: the
    worker exits when the process that forked it (the owner itself, or a forkserver) or the
    pool's owner is gone, including when that happened before this initializer ran."""
    parent = os.getppid()
    _prctl_pdeathsig(signal.SIGKILL)

    def gone() -> bool:
        return os.getppid() != parent or not _running(owner_pid)

    if gone():
        os._exit(1)
    _watch(gone)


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
    _watch(lambda: os.getppid() != parent_pid, stopping.set)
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
