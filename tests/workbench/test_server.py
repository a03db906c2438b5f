"""server_on_loopback: binds loopback, serves the page, refuses a taken port, frees it on stop."""

from __future__ import annotations

import logging
import socket
import time
import urllib.request

import pytest

from pvp.errors import PvpError
from tests.workbench.conftest import free_port
from workbench.errors import PortInUseError
from workbench.server import port_is_free, server_on_loopback, stop_server


def test_serves_html_on_loopback_and_frees_port_after_stop() -> None:
    port = free_port()
    server = server_on_loopback("127.0.0.1", port)
    try:
        assert server.get_host() == "127.0.0.1"
        assert server.get_port() == port
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as response:
            assert response.status == 200
            body = response.read().decode("utf-8", errors="replace")
        assert "<html" in body.lower()
        assert not port_is_free("127.0.0.1", port)
    finally:
        stop_server(server)
    # A plain listening socket can take the port right after stop().
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(("127.0.0.1", port))
        sock.listen(1)


def test_taken_port_is_a_project_error() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as blocker:
        blocker.bind(("127.0.0.1", 0))
        blocker.listen(1)
        port = blocker.getsockname()[1]
        with pytest.raises(PortInUseError) as info:
            server_on_loopback("127.0.0.1", port)
    assert isinstance(info.value, PvpError)
    message = str(info.value)
    assert str(port) in message and "\n" not in message


def test_second_server_on_same_port_is_refused(server) -> None:
    with pytest.raises(PortInUseError):
        server_on_loopback("127.0.0.1", server.get_port())


def test_a_client_leaving_mid_handshake_is_one_log_line(server, caplog) -> None:
    with caplog.at_level(logging.WARNING, logger="websockets.server"):
        with socket.create_connection(("127.0.0.1", server.get_port())) as client:
            client.sendall(b"GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n")  # then gone
        deadline = time.monotonic() + 10
        while not caplog.records and time.monotonic() < deadline:
            time.sleep(0.05)
    records = [r for r in caplog.records if r.name == "websockets.server"]
    assert len(records) == 1
    assert records[0].exc_info is None and records[0].levelno == logging.WARNING
    line = logging.Formatter("%(levelname)s %(name)s: %(message)s").format(records[0])
    assert "handshake" in line and "\n" not in line
