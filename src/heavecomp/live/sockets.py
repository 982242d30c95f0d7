"""The live loop's UDP sockets: bound, non-blocking, with one clear error on bad input.

A port in use is reported with the process that holds it where Linux's ``/proc``
tells that cheaply (:func:`port_holders`): a stale ``heavecomp live`` is the usual one.
"""

from __future__ import annotations

import errno
import os
import socket
import struct
from dataclasses import dataclass

from heavecomp._validation import HeavecompInputError

__all__ = ["LiveSockets", "open_sockets", "check_port", "check_host", "bind_error",
           "port_holders"]

#: Most holders of a port named in an error message.
MAX_HOLDERS = 3


def _bind(host: str, port: int, what: str, option: str) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind((host, port))
    except OSError as exc:
        s.close()
        raise bind_error(exc, host, port, what, option) from None
    s.setblocking(False)
    return s


def bind_error(exc: OSError, host: str, port: int, what: str, option: str) -> HeavecompInputError:
    """The one-line error for a failed bind of the ``what`` port, which ``option`` sets.

    Call it after closing the socket that failed. For a port in use (EADDRINUSE) the
    line names the processes that hold it (:func:`port_holders`) and the two ways out.
    """
    line = f"cannot bind the {what} port {host}:{port} ({option}): {exc.strerror or exc}"
    if exc.errno != errno.EADDRINUSE:
        return HeavecompInputError(line)
    held = port_holders(port, host)[:MAX_HOLDERS]
    if not held:
        return HeavecompInputError(f"{line}; stop the process that holds it or choose"
                                   f" another {option}")
    who = ", ".join(f"{pid} ({name})" for pid, name in held)
    pids = " ".join(str(pid) for pid, _ in held)
    return HeavecompInputError(f"{line}, held by process {who}; stop it, e.g. kill {pids},"
                               f" or choose another {option}")


def port_holders(port: int, host: str = "0.0.0.0") -> list[tuple[int, str]]:
    """Processes with a UDP socket bound to ``port`` where it clashes with ``host``.

    Linux only: the socket's inode from ``/proc/net/udp`` and ``udp6``, then the
    processes with that inode among their ``/proc/<pid>/fd`` (those this user may
    read; others are skipped silently). Elsewhere, or when nothing is found, ``[]``.

    Returns
    -------
    list of (int, str)
        (pid, command name), by pid.
    """
    links = {f"socket:[{inode}]" for inode in _udp_inodes(port, host)}
    if not links:
        return []
    try:
        pids = sorted(int(d) for d in os.listdir("/proc") if d.isdigit())
    except OSError:
        return []
    return [(pid, _command_name(pid)) for pid in pids if _holds(pid, links)]


def _udp_inodes(port: int, host: str) -> set[int]:
    """Inodes of the UDP sockets bound to ``port`` on ``host`` or on every address."""
    clash = {"0.0.0.0", "::", host, f"::ffff:{host}"} if host != "0.0.0.0" else None
    inodes = set()
    for table in ("/proc/net/udp", "/proc/net/udp6"):
        try:
            with open(table) as f:
                rows = f.read().splitlines()[1:]
        except OSError:
            continue
        for row in rows:  # sl local_address rem_address st ... uid timeout inode ...
            fields = row.split()
            addr, _, hexport = fields[1].partition(":")
            if (int(hexport, 16) == port and int(fields[9])
                    and (clash is None or _address(addr) in clash)):
                inodes.add(int(fields[9]))
    return inodes


def _address(hexaddr: str) -> str:
    """An address of ``/proc/net/udp`` (32-bit words in the host's byte order) as text."""
    raw = b"".join(struct.pack("=I", int(hexaddr[i:i + 8], 16))
                   for i in range(0, len(hexaddr), 8))
    return socket.inet_ntop(socket.AF_INET if len(raw) == 4 else socket.AF_INET6, raw)


def _holds(pid: int, links: set[str]) -> bool:
    """Whether process ``pid`` has one of the sockets ``links`` (``socket:[inode]``) open."""
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:  # not this user's, or gone
        return False
    for fd in fds:
        try:
            if os.readlink(f"/proc/{pid}/fd/{fd}") in links:
                return True
        except OSError:  # closed meanwhile
            continue
    return False


def _command_name(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/comm") as f:
            return f.read().strip() or "?"
    except OSError:
        return "?"


def check_port(name: str, port: int) -> int:
    """``port`` if it is a UDP port number 0..65535 (0: any free port), else one clear error."""
    if not isinstance(port, int) or not 0 <= port <= 65535:
        raise HeavecompInputError(f"{name} must be a port number 0..65535, got {port!r}")
    return port


def check_host(host: str) -> str:
    """The IPv4 address of ``host``, or one clear error."""
    try:
        return socket.gethostbyname(host)
    except (OSError, UnicodeError):
        raise HeavecompInputError(f"--host: cannot resolve {host!r} to an IPv4 address") from None


@dataclass
class LiveSockets:
    """The loop's sockets: MRU and winch receivers, and the command sender.

    Attributes
    ----------
    mru, winch : socket.socket
        Bound, non-blocking receivers.
    command : socket.socket
        Sender of the commands.
    command_addr : tuple of (str, int)
        Where commands go.
    """

    mru: socket.socket
    winch: socket.socket
    command: socket.socket
    command_addr: tuple[str, int]

    @property
    def mru_addr(self) -> tuple[str, int]:
        """(host, port) the MRU datagrams must be sent to."""
        return self.mru.getsockname()

    @property
    def winch_addr(self) -> tuple[str, int]:
        """(host, port) the winch feedback must be sent to."""
        return self.winch.getsockname()

    def close(self) -> None:
        """Close all three sockets."""
        for s in (self.mru, self.winch, self.command):
            s.close()

    def __enter__(self) -> LiveSockets:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_sockets(
    host: str = "127.0.0.1", mru_port: int = 5601, winch_port: int = 5602,
    command_port: int = 5603, command_host: str | None = None,
) -> LiveSockets:
    """Bind the MRU and winch ports on ``host`` and aim commands at ``command_host:command_port``.

    Port 0 binds any free port (see :attr:`LiveSockets.mru_addr`). Bad ports,
    unknown hosts and ports in use raise :class:`HeavecompInputError` with one line.
    """
    host = check_host(host)
    dest = check_host(command_host) if command_host is not None else host
    check_port("--mru-port", mru_port)
    check_port("--winch-port", winch_port)
    check_port("--command-port", command_port)
    if command_port == 0:
        raise HeavecompInputError("--command-port must name the winch's port, not 0")
    if mru_port and mru_port == winch_port:
        raise HeavecompInputError(f"--mru-port and --winch-port are both {mru_port}")
    mru = _bind(host, mru_port, "MRU", "--mru-port")
    try:
        winch = _bind(host, winch_port, "winch", "--winch-port")
    except HeavecompInputError:
        mru.close()
        raise
    cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cmd.setblocking(False)
    return LiveSockets(mru, winch, cmd, (dest, command_port))
