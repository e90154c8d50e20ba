"""The view's server against hostile pages and clients (issue 10, section 5): Host header,
served files, client cap, clients that never read, messages from browsers, stopping, escaping."""

import base64
import logging
import os
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pytest

from wbc.app.server import BEHIND_BYTES, MAX_CLIENTS, ViewServer, _OneLine, host_allowed, is_loopback


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def get(url: str, host: str | None = None) -> int:
    """HTTP status of GET url, with the Host header `host` if given."""
    req = urllib.request.Request(url, headers={"Host": host} if host else {})
    try:
        return urllib.request.urlopen(req, timeout=10).status
    except urllib.error.HTTPError as exc:
        return exc.code


def ws_handshake(port: int, path: str = "/ws/data", host: str | None = None) -> tuple[socket.socket, bytes]:
    """A raw websocket client that sends the opening handshake and then never reads."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=10)
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall((f"GET {path} HTTP/1.1\r\nHost: {host or f'127.0.0.1:{port}'}\r\nUpgrade: websocket\r\n"
                  f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
    head = b""
    while b"\r\n\r\n" not in head:
        chunk = sock.recv(1)
        if not chunk:
            break
        head += chunk
    return sock, head


def ws_frame(text: str) -> bytes:
    """A masked client text frame (RFC 6455), payload < 126 bytes."""
    data, mask = text.encode(), os.urandom(4)
    return bytes([0x81, 0x80 | len(data)]) + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data))


@pytest.fixture
def server():
    with ViewServer("127.0.0.1", free_port()) as s:
        yield s


def test_a_host_header_of_another_site_is_refused(server):
    """DNS rebinding: a page of evil.test resolving to 127.0.0.1 sends Host: evil.test:PORT."""
    for path in ("", "viz/wbc.js", "static/main.min.js"):
        assert get(server.url + path) == 200
        assert get(server.url + path, host=f"localhost:{server.port}") == 200
        assert get(server.url + path, host=f"evil.test:{server.port}") == 403
    sock, head = ws_handshake(server.port, host=f"evil.test:{server.port}")
    sock.close()
    assert head.startswith(b"HTTP/1.1 403"), head
    sock, head = ws_handshake(server.port)
    sock.close()
    assert head.startswith(b"HTTP/1.1 101"), head


def test_host_rules():
    assert host_allowed("127.0.0.1:7000", "127.0.0.1") and host_allowed("[::1]:7000", "127.0.0.1")
    assert host_allowed("localhost:7000", "127.0.0.1") and host_allowed("192.168.1.5:7000", "0.0.0.0")
    assert host_allowed("mybox:7000", "mybox")
    assert not host_allowed("evil.test:7000", "127.0.0.1") and not host_allowed("", "127.0.0.1")
    assert not host_allowed("localhost.evil.test", "127.0.0.1")
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost") and is_loopback("127.3.0.1")
    assert not is_loopback("0.0.0.0") and not is_loopback("::") and not is_loopback("192.0.2.1")


def test_only_the_viewers_files_are_served(server):
    assert get(server.url + "viz/wbc.js") == 200 and get(server.url + "viz/wbc.css") == 200
    for path in ("viz/screenshot.py", "viz/live-view.png", "viz/index.html", "viz/../wbc/server.py",
                 "viz/%2e%2e/pyproject.toml", "static/index.html", "static/main.js", "static/../__init__.py"):
        assert get(server.url + path) in (403, 404), path


def test_clients_beyond_the_cap_are_turned_away(server):
    socks = [ws_handshake(server.port) for _ in range(MAX_CLIENTS + 1)]
    try:
        deadline = time.time() + 10
        while len(server._data_clients) < MAX_CLIENTS and time.time() < deadline:
            time.sleep(0.05)
        time.sleep(0.2)
        assert len(server._data_clients) == MAX_CLIENTS
    finally:
        for sock, _ in socks:
            sock.close()


def test_a_client_that_never_reads_cannot_grow_the_server_and_is_cut_off(server, monkeypatch):
    """Its frames are dropped once it is BEHIND_BYTES behind (what the server holds for it stays
    bounded), and it is cut off once it has been behind for STALL_SECONDS."""
    import wbc.app.server

    monkeypatch.setattr(wbc.app.server, "STALL_SECONDS", 2.0)
    sock, head = ws_handshake(server.port)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    try:
        assert head.startswith(b"HTTP/1.1 101")
        deadline = time.time() + 10
        while not server._data_clients and time.time() < deadline:
            time.sleep(0.05)
        (client,) = server._data_clients
        message = {"type": "step", "x": [0.123456789] * 20000}          # ~240 kB a message
        held = []
        tic = time.time()
        while server._data_clients and time.time() - tic < 15:
            server.publish_data(message)
            held.append(client.pending)
            time.sleep(0.01)
        assert max(held) <= BEHIND_BYTES + 4 * 240_000, max(held)      # a batch or two past the mark
        assert not server._data_clients, "a client that never reads was kept"
        assert get(server.url) == 200                                   # the server still answers
    finally:
        sock.close()


def test_stop_returns_promptly_whatever_the_clients_do():
    server = ViewServer("127.0.0.1", free_port())
    socks = [ws_handshake(server.port, path) for path in ("/ws/data", "/ws/meshcat") for _ in range(4)]
    try:
        for _ in range(50):
            server.publish_data({"type": "step", "x": [1.0] * 5000})
        tic = time.monotonic()
        server.stop()
        assert time.monotonic() - tic < 2.0
        assert not server._thread.is_alive()
    finally:
        for sock, _ in socks:
            sock.close()


def test_messages_from_browsers_are_logged_once_each_and_counted(tmp_path):
    """Two browsers send 1 000 messages each: one line for each browser's first and one with its
    count when it goes, not a line per message (a flood must not flood stderr). Run in a child
    process so that its stderr is the server's own."""
    code = (
        "import socket, sys, time\n"
        "sys.path.insert(0, %r)\n"
        "from test_server_hardening import ws_handshake, ws_frame, free_port\n"
        "from wbc.app.server import ViewServer\n"
        "s = ViewServer('127.0.0.1', free_port())\n"
        "socks = [ws_handshake(s.port)[0] for _ in range(2)]\n"
        "for sock in socks:\n"
        "    sock.sendall(ws_frame('\\x1b[2Jhello') * 1000)\n"
        "time.sleep(2.0)\n"
        "s.stop()\n"
        "for sock in socks:\n"
        "    sock.close()\n" % os.path.dirname(__file__))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 4 and sum("ignored a 9-byte message" in line for line in lines) == 2, lines
    assert sum("ignored 1000 messages in all from 127.0.0.1" in line for line in lines) == 2, lines
    assert "Traceback" not in proc.stderr and "NotImplementedError" not in proc.stderr
    assert "Task was destroyed" not in proc.stderr and "\x1b" not in proc.stderr


def test_log_records_are_one_escaped_line():
    record = logging.LogRecord("tornado.general", logging.WARNING, __file__, 1, "bad path %s",
                               ("/\x1b[31mred\nsecond",), None)
    assert _OneLine().filter(record)
    assert record.getMessage() == "bad path /\\x1b[31mred\\nsecond"


def rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def test_wbc_serve_survives_forty_clients_that_never_read_and_stops_on_sigterm(tmp_path):
    """The attack of issue 10: 40 websocket clients that never read. The server stays small and
    answers, a hostile URL reaches no terminal, and SIGTERM stops it within 2 s."""
    from test_view import _start_serve

    proc, url = _start_serve("--port", str(free_port()), "--speed", "20")
    port = int(url.rsplit(":", 1)[1].strip("/"))
    socks = []
    try:
        start = rss_mib(proc.pid)
        for i in range(40):
            sock, _ = ws_handshake(port, "/ws/meshcat" if i % 2 else "/ws/data")
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            socks.append(sock)
        time.sleep(8.0)                                             # the replay streams meanwhile
        assert rss_mib(proc.pid) - start < 50, "clients that never read grew the server"   # measured: 2 MiB in 60 s
        assert get(url) == 200
        assert get(url + "%1b[2J%1b]0;owned%07") == 404
        proc.send_signal(15)
        tic = time.monotonic()
        rc = proc.wait(timeout=20)
        assert time.monotonic() - tic < 2.0 and rc == 143
    finally:
        for sock in socks:
            sock.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = proc.stderr.read()
    assert "\x1b" not in err and "Traceback" not in err and "Task was destroyed" not in err, err
