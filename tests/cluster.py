"""Single-node clusters for the tests on the real engines: ``make test-cluster``.

    python tests/cluster.py -- COMMAND...

brings up, in a temp dir and on 127.0.0.1 only, a Slurm cluster (munged, slurmctld, slurmd) and a Ray head,
runs COMMAND with the variables that point at them (``SLURM_CONF``, ``RAY_ADDRESS``, ``TD3LAB_CLUSTER``), and
stops every process it started, by its PID, whatever COMMAND did. As root it installs what is missing (Debian's
slurm-wlm and munge); otherwise it names what to install and exits 2. It exits 1 when a socket that was not
listening before is still listening afterwards.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

SLURM_TOOLS = ("munged", "slurmctld", "slurmd", "sbatch", "scontrol", "squeue", "scancel", "sinfo")
DEBIAN_PACKAGES = ("slurm-wlm", "munge")
RAY_NOTE = "pip install -e '.[ray]' (make test-cluster does)"


def log(message: str) -> None:
    print(f"cluster: {message}", file=sys.stderr, flush=True)


def missing_tools() -> list[str]:
    found = {t: shutil.which(t) or shutil.which(t, path="/usr/sbin:/sbin") for t in SLURM_TOOLS}
    return [t for t, path in found.items() if path is None]


def tool(name: str) -> str:
    return shutil.which(name) or shutil.which(name, path="/usr/sbin:/sbin") or name


def install_missing() -> None:
    """Debian's Slurm and munge when a tool is missing: installed as root, else named with exit 2."""
    missing = missing_tools()
    if not missing:
        return
    if os.geteuid() != 0:
        log(f"missing {', '.join(missing)}: install them as root "
            f"(apt-get install --no-install-recommends {' '.join(DEBIAN_PACKAGES)}), then rerun")
        raise SystemExit(2)
    log(f"installing {' '.join(DEBIAN_PACKAGES)} (missing: {', '.join(missing)})")
    cmd = ["apt-get", "install", "-y", "-q", "--no-install-recommends", *DEBIAN_PACKAGES]
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    if subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL).returncode != 0:
        subprocess.run(["apt-get", "update", "-q"], env=env, stdout=subprocess.DEVNULL, check=True)
        subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, check=True)
    if missing_tools():
        log(f"still missing after the install: {', '.join(missing_tools())}")
        raise SystemExit(2)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listening() -> set[tuple[str, int, int]]:
    """(address, port, socket inode) of every TCP socket listening on this machine, IPv4 and IPv6."""
    out = set()
    for name in ("tcp", "tcp6"):
        path = Path("/proc/net") / name
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] != "0A":  # LISTEN
                continue
            addr, port = fields[1].split(":")
            out.add((decode_address(addr), int(port, 16), int(fields[9])))
    return out


def decode_address(hex_addr: str) -> str:
    raw = bytes.fromhex(hex_addr)
    if len(raw) == 4:
        return socket.inet_ntop(socket.AF_INET, raw[::-1])
    words = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
    return socket.inet_ntop(socket.AF_INET6, words)


def descendants(pids: set[int]) -> set[int]:
    """``pids`` and every process below them, read from /proc."""
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:
            continue
        ppid = int(text.rsplit(")", 1)[1].split()[1])
        children.setdefault(ppid, []).append(int(stat.parent.name))
    out, todo = set(), list(pids)
    while todo:
        pid = todo.pop()
        if pid not in out:
            out.add(pid)
            todo += children.get(pid, [])
    return out


def marked(marker: bytes) -> set[int]:
    """Every process whose environment holds ``marker`` (``TD3LAB_CLUSTER=<dir>``): what the daemons started, also
    where it left their process tree (slurmstepd daemonizes, so its parent is init), and every job."""
    out = set()
    for environ in Path("/proc").glob("[0-9]*/environ"):
        try:
            if marker in environ.read_bytes().split(b"\0"):
                out.add(int(environ.parent.name))
        except OSError:
            continue
    return out - {os.getpid()}


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


class Cluster:
    """The daemons of one test session; ``stop`` ends each by its PID, then anything left below them."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.procs: list[tuple[str, subprocess.Popen]] = []
        self.seen: set[int] = set()
        self.env: dict[str, str] = {"TD3LAB_CLUSTER": str(root)}
        self.ray_tmp: Path | None = None

    def spawn(self, name: str, cmd: list[str], env: dict[str, str] | None = None) -> subprocess.Popen:
        out = open(self.root / f"{name}.log", "ab")  # noqa: SIM115 (closed with the process)
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env={**os.environ, **self.env, **(env or {})}, start_new_session=True)
        self.procs.append((name, proc))
        log(f"started {name} (pid {proc.pid})")
        return proc

    def watch(self) -> None:
        """Remember every process of the cluster (below the daemons, or marked: slurmstepd, the jobs, Ray's
        workers), to stop those left behind."""
        self.seen |= descendants({p.pid for _, p in self.procs}) | marked(f"TD3LAB_CLUSTER={self.root}".encode())

    # --- Slurm ---------------------------------------------------------------------------------------------

    def start_slurm(self) -> None:
        d = self.root / "slurm"
        for sub in ("state", "spool", "log"):
            (d / sub).mkdir(parents=True, exist_ok=True)
        key = d / "munge.key"
        key.write_bytes(os.urandom(1024))
        key.chmod(0o400)
        sock = d / "munge.socket"
        self.spawn("munged", [tool("munged"), "--foreground", "--force", f"--socket={sock}", f"--key-file={key}",
                              f"--log-file={d / 'log' / 'munged.log'}", f"--pid-file={d / 'munged.pid'}",
                              f"--seed-file={d / 'munged.seed'}"])
        wait_for(lambda: sock.exists(), 20, "munged's socket")
        node = subprocess.run([tool("slurmd"), "-C"], capture_output=True, text=True, check=True).stdout
        fields = dict(f.split("=", 1) for f in node.split() if "=" in f)
        conf = d / "slurm.conf"
        user = os.environ.get("USER") or "root"
        conf.write_text("\n".join([
            "ClusterName=td3lab",
            "SlurmctldHost=localhost",
            f"SlurmctldPort={free_port()}",
            f"SlurmdPort={free_port()}",
            f"SlurmUser={user}",
            f"SlurmdUser={user}",
            "CommunicationParameters=NoCtldInAddrAny,NoInAddrAny",
            f"AuthInfo=socket={sock},cred_expire=10",
            "CredType=cred/munge",
            "AuthType=auth/munge",
            "ProctrackType=proctrack/linuxproc",
            "TaskPlugin=task/none",
            "SelectType=select/cons_tres",
            "SelectTypeParameters=CR_CPU",
            "AccountingStorageType=accounting_storage/none",
            "JobAcctGatherType=jobacct_gather/none",
            "MpiDefault=none",
            "ReturnToService=2",
            "JobRequeue=1",
            "KillWait=30",
            "MinJobAge=600",
            f"StateSaveLocation={d / 'state'}",
            f"SlurmdSpoolDir={d / 'spool'}",
            f"SlurmctldPidFile={d / 'slurmctld.pid'}",
            f"SlurmdPidFile={d / 'slurmd.pid'}",
            f"SlurmctldLogFile={d / 'log' / 'slurmctld.log'}",
            f"SlurmdLogFile={d / 'log' / 'slurmd.log'}",
            f"NodeName=localhost NodeAddr=127.0.0.1 CPUs={fields['CPUs']} RealMemory={fields['RealMemory']} "
            "State=UNKNOWN",
            "PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP",
            "",
        ]))
        env = {"SLURM_CONF": str(conf)}
        self.env.update(env)
        self.spawn("slurmctld", [tool("slurmctld"), "-D", "-i", "-f", str(conf)], env)
        self.spawn("slurmd", [tool("slurmd"), "-D", "-N", "localhost", "-f", str(conf)], env)

        def idle() -> bool:
            out = subprocess.run([tool("sinfo"), "-h", "-o", "%t"], capture_output=True, text=True,
                                 env={**os.environ, **env})
            return out.returncode == 0 and out.stdout.strip() == "idle"

        wait_for(idle, 60, "the Slurm node to be idle")
        self.env["TD3LAB_CLUSTER_SLURM"] = "1"

    def stop_slurm_jobs(self) -> None:
        if "SLURM_CONF" in self.env:
            subprocess.run([tool("scancel"), "--full", f"--user={os.environ.get('USER') or 'root'}"],
                           env={**os.environ, **self.env}, capture_output=True)

    # --- Ray -----------------------------------------------------------------------------------------------

    def start_ray(self) -> None:
        ray = Path(sys.executable).parent / "ray"
        if not ray.exists():
            log(f"no Ray in {sys.executable}'s environment: {RAY_NOTE}; the Ray tests will skip")
            return
        port = free_port()
        d = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))  # Ray's socket paths must stay short
        self.ray_tmp = d
        # Ray binds its gRPC servers to every interface unless this is set (then to --node-ip-address only).
        # Ray 2.61 starts a head with token authentication on by default: the cluster's token is made here, in the
        # temp dir, and the tests' drivers read it from RAY_AUTH_TOKEN_PATH (Ray 2.60 accepts the same two keys).
        token = d / "auth_token"
        token.write_text(secrets.token_hex(32))
        token.chmod(0o600)
        env = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0", "RAY_AUTH_MODE": "token",
               "RAY_AUTH_TOKEN_PATH": str(token)}
        self.spawn("ray", [str(ray), "start", "--head", "--block", "--node-ip-address=127.0.0.1",
                           f"--port={port}", "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats",
                           f"--temp-dir={d}", f"--ray-client-server-port={free_port()}",
                           f"--node-manager-port={free_port()}", f"--object-manager-port={free_port()}"], env)
        self.env.update({"RAY_ADDRESS": f"127.0.0.1:{port}", **env})

        def up() -> bool:
            probe = "import ray; ray.init(); print(ray.cluster_resources().get('CPU', 0))"
            out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                                 env={**os.environ, **self.env}, timeout=120)
            return out.returncode == 0 and float(out.stdout.strip().splitlines()[-1] or 0) > 0

        wait_for(up, 120, "the Ray head")
        self.env["TD3LAB_CLUSTER_RAY"] = "1"

    # --- the end -------------------------------------------------------------------------------------------

    def stop(self) -> None:
        self.watch()
        self.stop_slurm_jobs()
        for name, proc in reversed(self.procs):
            if proc.poll() is None:
                self.watch()
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(30)
                except subprocess.TimeoutExpired:
                    log(f"{name} (pid {proc.pid}) ignored SIGTERM: SIGKILL")
                    proc.kill()
                    proc.wait()
            log(f"stopped {name} (pid {proc.pid}, exit {proc.returncode})")
        deadline = time.time() + 10
        while time.time() < deadline and any(alive(p) for p in self.seen):
            time.sleep(0.5)
        for pid in sorted(p for p in self.seen if alive(p)):
            log(f"pid {pid} outlived its daemon: SIGKILL")
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def wait_for(check, timeout_s: float, what: str) -> None:
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        try:
            if check():
                return
        except (subprocess.SubprocessError, OSError):
            pass
        time.sleep(1)
    raise RuntimeError(f"timed out after {timeout_s:.0f} s waiting for {what}")


LOOPBACK = ("127.0.0.1", "::ffff:127.0.0.1", "::1")  # ::ffff:127.0.0.1: 127.0.0.1 on an IPv6 socket


class ListenWatch(threading.Thread):
    """Samples the listening sockets every half second while the tests run: any new one bound to another address
    than loopback is remembered (and fails the run)."""

    def __init__(self, before: set[tuple[str, int]]) -> None:
        super().__init__(daemon=True)
        self.before, self.outside, self.done = before, set(), threading.Event()

    def run(self) -> None:
        while not self.done.wait(0.5):
            self.outside |= {(a, p) for a, p, _ in listening() if a not in LOOPBACK and (a, p) not in self.before}


def main(argv: list[str]) -> int:
    if "--" not in argv:
        print(__doc__, file=sys.stderr)
        return 2
    command = argv[argv.index("--") + 1:]
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # a CI timeout's SIGTERM still stops the daemons
    install_missing()
    before = {(a, p) for a, p, _ in listening()}
    root = Path(tempfile.mkdtemp(prefix="td3lab-cluster-"))
    cluster = Cluster(root)
    code = 1
    watch = ListenWatch(before)
    watch.start()
    try:
        cluster.start_slurm()
        cluster.start_ray()
        cluster.watch()
        (root / "daemons.json").write_text(json.dumps(sorted(cluster.seen)))
        (root / "env.sh").write_text("".join(f"export {k}={v}\n" for k, v in cluster.env.items()))
        log(f"running {' '.join(command)}")
        code = subprocess.run(command, env={**os.environ, **cluster.env}).returncode
        cluster.watch()
    finally:
        cluster.stop()
        watch.done.set()
        if watch.outside:
            log(f"listened on an address other than 127.0.0.1: {sorted(watch.outside)}")
            code = code or 1
        after = {(a, p) for a, p, _ in listening()}
        left = sorted(after - before)
        if left:
            log(f"still listening after the daemons stopped: {left}")
            code = code or 1
        else:
            log("no socket left listening that was not there before")
        if code == 0:
            for d in (root, cluster.ray_tmp):
                if d is not None:
                    shutil.rmtree(d, ignore_errors=True)
        else:
            log(f"the daemons' logs are in {root}")
    return code


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
