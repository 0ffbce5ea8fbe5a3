"""ArduPilot's Rover SITL (``ardurover``, motorboat model) as a child process: the real
autopilot for tests and for ``twin hil --vehicle sitl``.

``Sitl(home_lat, home_lon, speedup, defaults=[...])`` starts the binary the way
``../shared/sitl/start.sh`` does (``--model motorboat -I N --home LAT,LON,0,0
--defaults rover.parm,motorboat.parm[,yours]``, stored parameters wiped), with serial0
pushing MAVLink to ``udpclient:127.0.0.1:gcs_port`` (the driver listens there:
``connection`` is ``udpin:127.0.0.1:PORT``) and serial1 on TCP ``simstate_port`` for a
second client (SIMSTATE: the simulator's true position). The instance number is the
first whose ports (TCP 5760+10N..5763+10N, UDP 9002+10N, 9003+10N) are free, so several
can run on one machine. The child dies with its parent (``PR_SET_PDEATHSIG``) and
``stop()`` ends it by its PID. The binary is found in ``$TWIN_SITL_DIR`` or
``../shared/sitl`` beside the repository (``sitl_binary()``; None if absent).
"""

from __future__ import annotations

import ctypes
import os
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LAKE_PARM = REPO / "hardware" / "rigs" / "lake.parm"


def sitl_dir() -> Path:
    return Path(os.environ.get("TWIN_SITL_DIR") or REPO.parent / "shared" / "sitl")


def sitl_binary() -> Path | None:
    b = sitl_dir() / "ardurover"
    return b if b.is_file() and os.access(b, os.X_OK) else None


def _free(kind: int, port: int) -> bool:
    with socket.socket(socket.AF_INET, kind) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    with socket.socket(socket.AF_INET, kind) as s:  # ardurover binds its TCP ports on 0.0.0.0
        try:
            s.bind(("0.0.0.0", port))
            return True
        except OSError:
            return False


def free_instance(first: int = 1, last: int = 200) -> int:
    for n in range(first, last):
        tcp = [5760 + 10 * n + k for k in range(4)]
        udp = [9002 + 10 * n, 9003 + 10 * n, 5501 + 10 * n]
        if all(_free(socket.SOCK_STREAM, p) for p in tcp) and all(_free(socket.SOCK_DGRAM, p) for p in udp):
            return n
    raise RuntimeError("no free ArduPilot SITL instance (ports 5760+10N) on this machine")


def _die_with_parent() -> None:
    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


class Sitl:
    def __init__(self, home_lat: float, home_lon: float, speedup: float = 10.0, defaults: list[Path] | None = None,
                 workdir: str | Path | None = None, home_heading_deg: float = 0.0) -> None:
        binary = sitl_binary()
        if binary is None:
            raise FileNotFoundError(f"no ArduPilot SITL binary at {sitl_dir() / 'ardurover'}")
        self.speedup = float(speedup)
        self.instance = free_instance()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            self.gcs_port = s.getsockname()[1]
        self.connection = f"udpin:127.0.0.1:{self.gcs_port}"
        self.simstate_port = 5762 + 10 * self.instance
        self._tmp = None
        if workdir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix="twin-sitl-")
            workdir = self._tmp.name
        self.workdir = Path(workdir)
        here = sitl_dir()
        parms = [here / "rover.parm", here / "motorboat.parm", *(defaults or [])]
        self.args = [str(binary), "--model", "motorboat", "--speedup", f"{self.speedup:g}", "-I", str(self.instance),
                     "--home", f"{home_lat:.8f},{home_lon:.8f},0,{home_heading_deg:g}", "-w",
                     "--defaults", ",".join(str(p) for p in parms),
                     "--serial0", f"udpclient:127.0.0.1:{self.gcs_port}"]
        self._out = open(self.workdir / "sitl.out", "wb")
        self.proc = subprocess.Popen(self.args, cwd=self.workdir, stdout=self._out, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, preexec_fn=_die_with_parent)
        self.pid = self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        try:
            return (self.workdir / "sitl.out").read_text(errors="replace")
        except OSError:
            return ""

    def stop(self) -> int | None:
        """End the child by its PID (SIGTERM, then SIGKILL after 5 s); its exit code."""
        if self.proc.poll() is None:
            os.kill(self.pid, signal.SIGTERM)
            try:
                self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                os.kill(self.pid, signal.SIGKILL)
                self.proc.wait(5.0)
        self._out.close()
        if self._tmp is not None:
            self._tmp.cleanup()
        return self.proc.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


def wait_port(port: int, timeout_s: float = 10.0) -> bool:
    t_end = time.monotonic() + timeout_s
    while time.monotonic() < t_end:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return True
        time.sleep(0.05)
    return False
