"""Separate hosts on one machine: Linux network namespaces joined by a private switch (issue 15).

A :class:`PrivateNetwork` gives each of its hosts (the bridge, one per controller
node) a network namespace of its own with one interface, ``eth0``, on the
private subnet :data:`SUBNET`. The hosts' interfaces are the ends of veth
pairs whose other ends sit on a Linux bridge device inside one more namespace,
the switch: the network touches no interface of the machine and no namespace
but its own, so several private networks (parallel runs and tests) can use the
same subnet without meeting.

DDS over it (:meth:`PrivateNetwork.ros_environment`):

* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` with ``ROS_STATIC_PEERS`` = the
  hosts' addresses: discovery sends unicast to those addresses only, never
  multicast (which ``SUBNET`` would use). That is also what a substation LAN
  wants: the peers are known, and nothing is announced to other machines.
* ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``: Fast DDS would otherwise carry data
  between processes of one machine through shared memory (``/dev/shm`` is the
  same in every network namespace), and the data would bypass the links.

Names: the namespaces are ``ia<owner pid in hex>-<host>`` (and ``-sw`` for the
switch). A network whose owner has died (SIGKILL leaves it no chance) is
removed by the reaper process each network starts (``python -m
interarea.wire.netns --reap``: it polls the owner's pid), and again by the next
:meth:`PrivateNetwork.up` on the machine (:func:`remove_orphans`).

Needs root (``CAP_SYS_ADMIN`` and ``CAP_NET_ADMIN``) and iproute2's ``ip``:
:func:`unavailable` says why not, in one line.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import re
import shutil
import signal
import subprocess
import sys
import time

from interarea.core.errors import UserError

#: The private subnet of every network (/24); host k gets .(k + 1).
SUBNET = "10.213.0"
PREFIX_LEN = 24
#: How often the reaper looks for its owner, s.
REAP_POLL_S = 0.2
_NAME = re.compile(r"ia([0-9a-f]+)-([a-z0-9_]+)$")
_CLONE_NEWNET = 0x40000000


def unavailable() -> str | None:
    """Why private networks cannot be made here (one line), or None when they can."""
    if os.name != "posix" or not sys.platform.startswith("linux"):
        return "network namespaces need Linux"
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add: Operation not permitted)"
    if shutil.which("ip") is None:
        return "network namespaces need iproute2's `ip` command (not found on PATH)"
    return None


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run(["ip", *args], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise UserError(f"ip {' '.join(args)}: {r.stderr.strip() or 'exit status ' + str(r.returncode)}")
    return r


def namespaces() -> list[str]:
    """Names of the machine's network namespaces (``ip netns list``)."""
    r = _ip("netns", "list", check=False)
    return [ln.split()[0] for ln in r.stdout.splitlines() if ln.strip()]


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, exited but not yet reaped, counts as ended)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except OSError:
        return False


def owned_by(pid: int) -> list[str]:
    """The project's namespaces whose owner is ``pid``."""
    return [n for n in namespaces() if (m := _NAME.match(n)) and int(m.group(1), 16) == pid]


def remove_orphans() -> list[str]:
    """Delete the project's namespaces whose owner process is gone; their names.

    A pid reused by an unrelated process keeps an orphan alive until that
    process ends too: the cost of naming networks by pid, which needs no state
    on disk.
    """
    gone = [n for n in namespaces() if (m := _NAME.match(n)) and not _alive(int(m.group(1), 16))]
    for n in gone:
        _ip("netns", "del", n, check=False)
    return gone


class PrivateNetwork:
    """Hosts in network namespaces of their own on one private subnet.

    Parameters
    ----------
    hosts : list of str
        Host names (lower-case letters, digits, ``_``), e.g. ``["bridge", "csc", "svc", "cps"]``;
        at most 250.
    owner : int, optional
        The pid the network belongs to (default: this process); its namespaces are
        removed when it dies.

    Examples
    --------
    >>> net = PrivateNetwork(["bridge", "csc"])          # doctest: +SKIP
    >>> with net:                                       # doctest: +SKIP
    ...     subprocess.run(net.command("csc", ["hostname", "-I"]))
    """

    def __init__(self, hosts, owner: int | None = None):
        self.hosts = list(hosts)
        bad = [h for h in self.hosts if not re.fullmatch(r"[a-z0-9_]+", h) or h == "sw"]
        if bad or not 0 < len(self.hosts) <= 250 or len(set(self.hosts)) != len(self.hosts):
            raise ValueError(f"host names must be distinct, [a-z0-9_]+ and not 'sw': {self.hosts!r}")
        self.owner = int(owner if owner is not None else os.getpid())
        self.tag = f"ia{self.owner:x}"
        self.switch = f"{self.tag}-sw"
        self._reaper: subprocess.Popen | None = None
        self._made: list[str] = []

    # -- naming ---------------------------------------------------------------------------------
    def namespace(self, host: str) -> str:
        """The namespace of ``host``."""
        if host not in self.hosts:
            raise KeyError(f"no host {host!r} in this network (hosts: {', '.join(self.hosts)})")
        return f"{self.tag}-{host}"

    def address(self, host: str) -> str:
        """The IPv4 address of ``host`` on the private subnet."""
        return f"{SUBNET}.{self.hosts.index(host) + 1}"

    def command(self, host: str, cmd: list) -> list:
        """``cmd`` run inside ``host``'s namespace (``ip netns exec``; the pid is the command's own)."""
        return ["ip", "netns", "exec", self.namespace(host), *map(str, cmd)]

    def ros_environment(self) -> dict:
        """The variables DDS needs on this network (see the module docstring)."""
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
                "ROS_STATIC_PEERS": ";".join(self.address(h) for h in self.hosts),
                "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}

    def traffic(self) -> dict:
        """Per host, what its ``eth0`` has carried so far: ``{"rx_bytes", "rx_packets", "tx_bytes",
        "tx_packets"}`` (the kernel's counters, ``ip -s``). The proof that a run's messages crossed the links."""
        import json

        out = {}
        for h in self.hosts:
            r = _ip("-j", "-s", "-n", self.namespace(h), "link", "show", "eth0")
            st = json.loads(r.stdout)[0]["stats64"]
            out[h] = {f"{d}_{k}": int(st[d][k]) for d in ("rx", "tx") for k in ("bytes", "packets")}
        return out

    # -- life cycle -----------------------------------------------------------------------------
    def up(self) -> None:
        """Make the switch and the hosts; on any failure, remove what was made and raise UserError."""
        why = unavailable()
        if why:
            raise UserError(why)
        remove_orphans()
        mine = owned_by(self.owner)
        if mine:
            raise UserError(f"process {self.owner} already has a private network ({', '.join(mine)})")
        try:
            self._reaper = subprocess.Popen([sys.executable, "-m", "interarea.wire.netns", "--reap",
                                             str(self.owner)], start_new_session=True,
                                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                            stderr=subprocess.DEVNULL)
            self._add(self.switch)
            _ip("-n", self.switch, "link", "add", "br0", "type", "bridge")
            _ip("-n", self.switch, "link", "set", "br0", "up")
            for k, h in enumerate(self.hosts):
                ns = self._add(self.namespace(h))
                # The veth is made inside the host's namespace and its peer moved to the switch at
                # once: no interface of the network ever appears in the machine's own namespace.
                _ip("-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", f"p{k}",
                    "netns", self.switch)
                _ip("-n", self.switch, "link", "set", f"p{k}", "master", "br0", "up")
                _ip("-n", ns, "addr", "add", f"{self.address(h)}/{PREFIX_LEN}", "dev", "eth0")
                _ip("-n", ns, "link", "set", "eth0", "up")
                _ip("-n", ns, "link", "set", "lo", "up")
        except BaseException:
            self.down()
            raise

    def _add(self, ns: str) -> str:
        _ip("netns", "add", ns)
        self._made.append(ns)
        return ns

    def down(self) -> None:
        """Remove every namespace of the network (and so its links) and stop the reaper."""
        for ns in reversed(self._made):
            _ip("netns", "del", ns, check=False)
        self._made = []
        if self._reaper is not None:
            self._reaper.terminate()
            try:
                self._reaper.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._reaper.kill()
            self._reaper = None

    def enter(self, host: str) -> None:
        """Move this process's calling thread (and the threads it starts later) into ``host``'s namespace.

        Called before ``rclpy.init``: the DDS threads are made afterwards and inherit it.
        Python 3.11 has no ``os.setns`` (3.12 does), hence ctypes.
        """
        libc = ctypes.CDLL(None, use_errno=True)
        fd = os.open(f"/run/netns/{self.namespace(host)}", os.O_RDONLY)
        try:
            if libc.setns(fd, _CLONE_NEWNET) != 0:
                err = ctypes.get_errno()
                raise UserError(f"setns into {self.namespace(host)}: {os.strerror(err)}")
        finally:
            os.close(fd)

    def join(self, host: str) -> None:
        """Make this process ``host`` before it starts ROS 2: :meth:`enter` its namespace and set
        :meth:`ros_environment` in ``os.environ`` (what the processes it starts inherit too)."""
        os.environ.update(self.ros_environment())
        self.enter(host)

    def __enter__(self) -> "PrivateNetwork":
        self.up()
        return self

    def __exit__(self, *exc) -> None:
        self.down()


def _reap(owner: int) -> int:
    """Wait for ``owner`` to end, then delete its namespaces (the reaper process's body)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)       # a terminal's Ctrl-C is the owner's to handle
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    while not stop and _alive(owner):
        time.sleep(REAP_POLL_S)
    if not stop:
        for n in owned_by(owner):
            _ip("netns", "del", n, check=False)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m interarea.wire.netns",
                                description="Remove the private network of a process once it has ended "
                                            "(started by PrivateNetwork.up; not meant to be run by hand).")
    p.add_argument("--reap", type=int, metavar="PID", required=True, help="the owner's pid")
    return _reap(p.parse_args(argv).reap)


if __name__ == "__main__":
    sys.exit(main())
