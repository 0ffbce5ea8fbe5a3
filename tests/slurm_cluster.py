"""A private single-node SLURM cluster for tests: munged, slurmctld and slurmd from
Debian's ``slurm-wlm`` and ``munge`` packages, all under one temporary folder.

Everything is private to the folder (its own munge key and socket, free ports, state and
spool directories), so several test sessions on one machine do not meet. The node is
127.0.0.1 with ``CPUS`` CPUs in partition ``debug``. Clients (``sbatch``, ``squeue``,
dask-jobqueue) find the cluster through ``SLURM_CONF`` in ``env``.

``python tests/slurm_cluster.py DIR`` starts one by hand and prints its ``SLURM_CONF``
(stop it with ``kill`` of the pids in DIR/*.pid).
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

CPUS = 8  # more than this machine has (config_overrides): the tests run several one-core jobs at once
PARTITION = "debug"
NODE = "twinnode"
DAEMONS = ("munged", "slurmctld", "slurmd")


def why_not() -> str | None:
    """Why a cluster cannot start here (None: it can)."""
    missing = [d for d in DAEMONS + ("sbatch", "squeue", "scontrol") if not _which(d)]
    if missing:
        return f"SLURM is not installed ({', '.join(missing)} missing: apt-get install slurm-wlm munge)"
    if os.geteuid() != 0:
        return "starting slurmd needs root"
    return None


def _which(name: str) -> str | None:
    return shutil.which(name) or shutil.which(name, path="/usr/sbin:/sbin")


def _free_ports(n: int) -> list[int]:
    socks = [socket.socket() for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


CONF = """\
ClusterName=twintest
SlurmctldHost={host}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
AuthType=auth/munge
AuthInfo=socket={dir}/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation={dir}/state
SlurmdSpoolDir={dir}/spool
SlurmctldPidFile={dir}/slurmctld.pid
SlurmdPidFile={dir}/slurmd.pid
SlurmctldLogFile={dir}/slurmctld.log
SlurmdLogFile={dir}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SlurmdParameters=config_overrides
ReturnToService=2
MinJobAge=600
KillWait=2
MessageTimeout=5
SchedulerParameters=sched_interval=2
NodeName={node} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory=8000 State=UNKNOWN
PartitionName={partition} Nodes={node} Default=YES MaxTime=INFINITE State=UP
"""


class SlurmCluster:
    """Start with ``start()``, stop with ``stop()``; ``env`` has ``SLURM_CONF``."""

    def __init__(self, folder: str | os.PathLike) -> None:
        self.dir = Path(folder).resolve()
        self.conf = self.dir / "slurm.conf"
        self.env = {**os.environ, "SLURM_CONF": str(self.conf)}
        self.procs: list[subprocess.Popen] = []

    def start(self, timeout_s: float = 60.0) -> "SlurmCluster":
        d = self.dir
        for sub in ("state", "spool"):
            (d / sub).mkdir(parents=True, exist_ok=True)
        d.chmod(0o700)
        key = d / "munge.key"
        key.write_bytes(os.urandom(1024))
        key.chmod(0o600)
        ctld_port, slurmd_port = _free_ports(2)
        self.conf.write_text(CONF.format(host=socket.gethostname().split(".")[0], dir=d, ctld_port=ctld_port,
                                         slurmd_port=slurmd_port, node=NODE, cpus=CPUS, partition=PARTITION))
        self._daemon(["munged", "-F", "--force", f"--socket={d}/munge.socket", f"--key-file={key}",
                      f"--pid-file={d}/munged.pid", f"--log-file={d}/munged.log", f"--seed-file={d}/munged.seed"])
        self._wait(lambda: (d / "munge.socket").exists(), timeout_s, "munged")
        self._daemon(["slurmctld", "-D", "-i", "-f", str(self.conf)])
        self._daemon(["slurmd", "-D", "-N", NODE, "-f", str(self.conf)])
        self._wait(self._node_idle, timeout_s, "the node to be idle")
        return self

    def _daemon(self, argv: list[str]) -> None:
        log = open(self.dir / f"{argv[0]}.stderr", "wb")
        self.procs.append(subprocess.Popen([_which(argv[0]), *argv[1:]], env=self.env, stdout=log,
                                           stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                           start_new_session=True))
        log.close()

    def _node_idle(self) -> bool:
        out = self.run("sinfo", "-h", "-N", "-o", "%T", check=False)
        return out.strip() == "idle"

    def _wait(self, ready, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not ready():
            dead = [p for p in self.procs if p.poll() is not None]
            if dead or time.monotonic() > deadline:
                logs = "\n".join(f"--- {f.name}\n{f.read_text(errors='replace')[-2000:]}"
                                 for f in sorted(self.dir.glob("*.log")) + sorted(self.dir.glob("*.stderr")))
                self.stop()
                raise RuntimeError(f"SLURM test cluster: gave up waiting for {what}\n{logs}")
            time.sleep(0.2)

    def run(self, *argv: str, check: bool = True) -> str:
        """A SLURM client command against this cluster; its stdout."""
        proc = subprocess.run(argv, env=self.env, capture_output=True, text=True, timeout=30)
        if check and proc.returncode:
            raise RuntimeError(f"{' '.join(argv)}: {proc.stderr.strip()}")
        return proc.stdout

    def queue(self) -> list[str]:
        """Ids of the jobs squeue lists (pending or running)."""
        return self.run("squeue", "-h", "-o", "%i").split()

    def stop(self) -> None:
        if self.procs and self.conf.exists():
            subprocess.run(["scancel", "--full", "-u", "root"], env=self.env, capture_output=True, timeout=30)
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in reversed(self.procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        self.procs = []


if __name__ == "__main__":
    cluster = SlurmCluster(sys.argv[1]).start()
    print(f"SLURM_CONF={cluster.conf}")
