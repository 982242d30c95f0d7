"""The live loop's UDP sockets: bound, non-blocking, with one clear error on bad input."""

from __future__ import annotations

import socket
from dataclasses import dataclass

from heavecomp._validation import HeavecompInputError

__all__ = ["LiveSockets", "open_sockets", "check_port", "check_host"]


def _bind(host: str, port: int, what: str) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind((host, port))
    except OSError as exc:
        s.close()
        reason = exc.strerror or str(exc)
        raise HeavecompInputError(f"cannot bind the {what} port {host}:{port}: {reason}") from None
    s.setblocking(False)
    return s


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
    mru = _bind(host, mru_port, "MRU")
    try:
        winch = _bind(host, winch_port, "winch")
    except HeavecompInputError:
        mru.close()
        raise
    cmd = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    cmd.setblocking(False)
    return LiveSockets(mru, winch, cmd, (dest, command_port))
