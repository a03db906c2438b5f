"""Start a viser server on a fixed loopback port, or fail loudly."""

from __future__ import annotations

import contextlib
import errno
import io
import logging
import socket

import viser

from pvp.errors import ConfigError
from workbench.address import VIEW_HOST, VIEW_PORT
from workbench.errors import PortInUseError

logger = logging.getLogger(__name__)
_HANDSHAKE_LOGGER = "websockets.server"  # where viser's websockets server logs a failed handshake


class _OneLineHandshakeFailures(logging.Filter):
    """A client that goes away during the websocket handshake is one line, not 30 of traceback.

    A browser tab closed or reloaded while it connects is an ordinary event of a local view.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info and record.getMessage() == "opening handshake failed":
            exc = record.exc_info[1]
            record.msg, record.args = "a browser left during its connection handshake (%s)", (exc,)
            record.exc_info = record.exc_text = None
            record.levelno, record.levelname = logging.WARNING, "WARNING"  # not our error
        return True


def _quiet_handshake_failures() -> None:
    handshake = logging.getLogger(_HANDSHAKE_LOGGER)
    if not any(isinstance(f, _OneLineHandshakeFailures) for f in handshake.filters):
        handshake.addFilter(_OneLineHandshakeFailures())


def _socket_address(host: str, port: int) -> tuple[socket.AddressFamily, tuple]:
    """The address family and socket address ``host:port`` binds, or a one-line error."""
    if isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535:
        raise ConfigError(f"--port must be in 1..65535 (got {port})")
    try:
        family, _, _, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    except (socket.gaierror, UnicodeError) as exc:
        raise ConfigError(
            f"--host {host!r} cannot be resolved ({getattr(exc, 'strerror', None) or exc}); "
            "pass one of this machine's addresses, such as 127.0.0.1"
        ) from None
    return family, address


def port_is_free(host: str, port: int) -> bool:
    """Whether a TCP server could listen on ``host:port`` now.

    Args:
        host: Address to bind, e.g. "127.0.0.1".
        port: TCP port, 1..65535.

    Returns:
        True if a listening socket could be bound (as the viser server would, with
        SO_REUSEADDR, so a port in TIME_WAIT counts as free).

    Raises:
        ConfigError: The port is out of range, or ``host`` is not an address of this machine.
    """
    family, address = _socket_address(host, port)
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind(address)
        except OSError as exc:
            if exc.errno in (errno.EADDRINUSE, errno.EACCES):
                return False
            if exc.errno == errno.EADDRNOTAVAIL:
                raise ConfigError(
                    f"--host {host} is not an address of this machine; pass 127.0.0.1 (this "
                    "machine only) or one of its own addresses"
                ) from None
            raise
    return True


def check_address(host: str, port: int) -> None:
    """Fail with one line, before anything is built, unless a view can listen on host:port.

    Raises:
        ConfigError: The port is out of range or the host not an address of this machine.
        PortInUseError: The port is taken.
    """
    if not port_is_free(host, port):
        raise PortInUseError(_in_use(host, port))


def _in_use(host: str, port: int) -> str:
    return f"port {port} on {host} is already in use; stop the other program or pass another --port"


def server_on_loopback(host: str = VIEW_HOST, port: int = VIEW_PORT) -> viser.ViserServer:
    """Start a viser server on exactly ``host:port``.

    Viser itself silently moves to the next free port when the requested one is taken; a
    workbench URL that changes under the user is worse than an error, so check before and after.
    Call :func:`stop_server` (or ``server.stop()``) to shut it down; the port is free again
    when that returns.

    Args:
        host: Address to bind. Loopback by default; pass another only when asked to.
        port: TCP port.

    Returns:
        The running server.

    Raises:
        ConfigError: The port is out of range or the host not an address of this machine.
        PortInUseError: If the port is already taken.
    """
    check_address(host, port)
    _quiet_handshake_failures()
    # viser prints a rich banner to stdout whatever `verbose` says; keep it off a TUI's screen.
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host=host, port=port, verbose=False)
    if server.get_port() != port:  # someone took it between the check and the bind
        stop_server(server)
        raise PortInUseError(_in_use(host, port))
    logger.info("viser server on http://%s:%d", host, port)
    return server


def stop_server(server: viser.ViserServer) -> None:
    """Stop a viser server without its "Server stopped" line on stdout.

    The port is free when this returns.

    Args:
        server: A running server.
    """
    # viser prints from its loop thread, which stop() joins, so the redirect covers it.
    with contextlib.redirect_stdout(io.StringIO()):
        server.stop()
    logger.info("viser server stopped")
