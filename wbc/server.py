"""The browser view's server: meshcat's viewer and wbc's page, on 127.0.0.1, in this process.

wbc does not start meshcat's own server (it listens on every address and outlives its parent
when that dies by SIGTERM). This one is a tornado application on a thread of the calling
process, so it stops with it: nothing is left holding a port.

    GET  /                   the page viz/index.html: meshcat viewer + image planes + error curve
    GET  /viz/wbc.js, .css   the page's assets (nothing else of viz/ is served)
    GET  /static/main.min.js meshcat's viewer, from its wheel
    WS   /ws/meshcat         meshcat commands (msgpack), the scene replayed to every new browser
    WS   /ws/data            JSON messages for the image planes and the curve (see wbc.view)

It binds `host` (127.0.0.1 unless the user asks otherwise) and, if `port` is taken, the next
free one; `url` is the address actually served.

What a hostile page or client cannot do: a request whose Host header names neither an IP
address, nor localhost, nor the `host` given is refused (403: a page of another site that
resolves its name to 127.0.0.1 cannot read the view); at most MAX_CLIENTS browsers per socket;
a browser that falls more than its backlog + MAX_PENDING_BYTES behind is dropped (one that
never reads cannot grow the server); messages from browsers are ignored with one line on
stderr; `stop` returns within about STOP_SECONDS whatever the clients do. Everything logged
is escaped to one printable line (a request path cannot write to the terminal).
"""

from __future__ import annotations

import asyncio
import ipaddress
import json
import logging
import os
import socket
import sys
import threading
from collections import OrderedDict
from pathlib import Path

import tornado.httpserver
import tornado.netutil
import tornado.web
import tornado.websocket
import umsgpack
from meshcat.servers.zmqserver import VIEWER_ROOT

from .errors import InputError
from .jsonio import finite_or_null
from .resources import shipped_dir
from .text import one_line

PORT_ATTEMPTS = 100
MAX_CLIENTS = 16                  # browsers per websocket endpoint
MAX_PENDING_BYTES = 16 << 20      # what a browser may lag behind, beyond the scene sent on opening
STOP_SECONDS = 1.0                # how long `stop` waits for connections to close before cutting them
VIEWER_FILES = {"wbc.js", "wbc.css"}   # of viz/, the only files the page needs
MESHCAT_FILES = {"main.min.js"}        # of meshcat's viewer folder
logging.getLogger("tornado.access").setLevel(logging.ERROR)   # no line per request on stderr


class _OneLine(logging.Filter):
    """Every tornado log record as one escaped, printable line (no terminal control from a URL)."""

    def filter(self, record):
        record.msg, record.args = one_line(record.getMessage()), ()
        record.exc_info = record.exc_text = None
        return True


for _name in ("tornado.access", "tornado.application", "tornado.general"):
    logging.getLogger(_name).addFilter(_OneLine())


def is_loopback(host: str) -> bool:
    """Whether `host` (a name or an address) is this machine's loopback."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def host_allowed(header: str, bound: str) -> bool:
    """Whether a request's Host header may reach the view: an IP address (a DNS name of another
    site cannot be rebound to it), localhost, or the name the server was bound with."""
    name = header.rsplit(":", 1)[0] if header.count(":") == 1 or header.startswith("[") and "]:" in header \
        else header
    name = name.strip("[]").lower()
    if not name:
        return False
    if name in ("localhost", bound.strip("[]").lower()):
        return True
    try:
        ipaddress.ip_address(name)
        return True
    except ValueError:
        return False


class _Guarded:
    """Refuse requests whose Host header is not the view's (DNS rebinding)."""

    def prepare(self):
        if not host_allowed(self.request.host, self.server.host):
            raise tornado.web.HTTPError(403, "Host not allowed")


class _Socket(_Guarded, tornado.websocket.WebSocketHandler):
    """A browser's websocket: on opening it gets what was published so far, then every update."""

    binary = False
    pending = 0        # bytes written to this browser and not yet flushed to its socket
    allowance = 0

    def initialize(self, server: "ViewServer"):
        self.server = server

    def clients(self) -> set:
        raise NotImplementedError

    def backlog(self) -> list:
        raise NotImplementedError

    def check_origin(self, origin):
        return super().check_origin(origin)   # same origin only (tornado's default), explicit

    def open(self):
        if len(self.clients()) >= MAX_CLIENTS:
            self.close(1013, f"at most {MAX_CLIENTS} browsers")
            return
        backlog = self.backlog()
        self.allowance = sum(len(m) for m in backlog) + MAX_PENDING_BYTES
        self.clients().add(self)
        for message in backlog:
            _send(self, message, self.binary)

    def on_message(self, message):
        size = len(message)
        print(one_line(f"wbc view: ignored a {size}-byte message from {self.request.remote_ip} on "
                       f"{self.request.path} (the view only sends)"), file=sys.stderr, flush=True)

    def on_close(self):
        self.clients().discard(self)


class _MeshcatSocket(_Socket):
    binary = True

    def clients(self):
        return self.server._meshcat_clients

    def backlog(self):
        return self.server._scene_snapshot()


class _DataSocket(_Socket):
    def clients(self):
        return self.server._data_clients

    def backlog(self):
        return self.server._data_snapshot()


class _Page(_Guarded, tornado.web.RequestHandler):
    def initialize(self, server: "ViewServer", path: Path):
        self.server, self.path = server, path

    def get(self):
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.set_header("Cache-Control", "no-store")
        self.write(self.path.read_bytes())


class _Files(_Guarded, tornado.web.StaticFileHandler):
    """Static files of one folder, only those named in `allowed`."""

    def initialize(self, server: "ViewServer", path: str, allowed: set[str]):
        super().initialize(path)
        self.server, self.allowed = server, allowed

    def validate_absolute_path(self, root, absolute_path):
        if Path(absolute_path).name not in self.allowed or os.path.dirname(absolute_path) != os.path.abspath(root):
            raise tornado.web.HTTPError(404)
        return super().validate_absolute_path(root, absolute_path)


def _send(client, message, binary: bool) -> bool:
    """Write to a websocket; False if it has closed (a browser tab went away) or has fallen
    too far behind (more than its allowance unflushed), in which case it is cut off."""
    if client.pending + len(message) > client.allowance:
        client.ws_connection and client.ws_connection._abort()
        return False
    try:
        future = client.write_message(message, binary=binary)
    except tornado.websocket.WebSocketClosedError:
        return False
    client.pending += len(message)

    def flushed(f, size=len(message)):
        client.pending -= size
        f.exception()   # a close mid-write is not an error

    future.add_done_callback(flushed)
    return True


def _bind(host: str, port: int) -> tuple[list[socket.socket], int]:
    """Sockets bound to (host, port), or to the next free port after it."""
    if not host.strip():
        raise InputError(f"--host {host!r}: expected an address (127.0.0.1, localhost, ::1 or another of "
                         "this machine's)")
    for candidate in range(port, port + PORT_ATTEMPTS):
        try:
            return tornado.netutil.bind_sockets(candidate, address=host), candidate
        except socket.gaierror:
            raise InputError(f"--host {host!r}: not an address this machine can listen on") from None
        except OSError as exc:
            if exc.errno == 99:  # EADDRNOTAVAIL: not one of this machine's addresses
                raise InputError(f"--host {host!r}: not an address of this machine") from None
            continue
    raise InputError(f"no free port in {port} .. {port + PORT_ATTEMPTS - 1} on {host}")


class ViewServer:
    """Serve the view on a background thread; publish scene commands and data from any thread."""

    def __init__(self, host: str = "127.0.0.1", port: int = 7000):
        self.host = host
        self._lock = threading.Lock()
        self._scene: OrderedDict[tuple, bytes] = OrderedDict()
        self._data: list[str] = []
        self._meshcat_clients: set = set()
        self._data_clients: set = set()
        self._connected = threading.Event()
        sockets, self.port = _bind(host, port)
        shown = f"[{host}]" if ":" in host else host
        self.url = f"http://{shown}:{self.port}/"
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._serve, args=(sockets,), name="wbc-view", daemon=True)
        self._thread.start()
        self._ready.wait()

    # -- the thread --------------------------------------------------------------------
    def _serve(self, sockets):
        self._loop = asyncio.new_event_loop()
        asyncio.set_event_loop(self._loop)
        viz = shipped_dir("viz")
        app = tornado.web.Application([
            (r"/", _Page, {"server": self, "path": viz / "index.html"}),
            (r"/viz/(.*)", _Files, {"server": self, "path": str(viz), "allowed": VIEWER_FILES}),
            (r"/static/(.*)", _Files, {"server": self, "path": VIEWER_ROOT, "allowed": MESHCAT_FILES}),
            (r"/ws/meshcat", _MeshcatSocket, {"server": self}),
            (r"/ws/data", _DataSocket, {"server": self}),
        ], websocket_ping_interval=10, log_function=lambda handler: None)
        self._http = tornado.httpserver.HTTPServer(app)
        self._http.add_sockets(sockets)
        self._loop.call_soon(self._ready.set)
        self._loop.run_forever()
        self._loop.close()

    def stop(self) -> None:
        """Close every connection and listening socket, and end the thread."""
        if not self._thread.is_alive():
            return

        async def shutdown():
            self._http.stop()
            for client in list(self._meshcat_clients) + list(self._data_clients):
                client.ws_connection and client.ws_connection._abort()   # no handshake with a client that may not read
            try:
                await asyncio.wait_for(self._http.close_all_connections(), STOP_SECONDS)
            except asyncio.TimeoutError:
                pass
            others = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for task in others:
                task.cancel()
            await asyncio.gather(*others, return_exceptions=True)
            self._loop.stop()

        asyncio.run_coroutine_threadsafe(shutdown(), self._loop)
        self._thread.join(timeout=2 * STOP_SECONDS)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    # -- publishing --------------------------------------------------------------------
    def publish(self, commands: list[dict]) -> None:
        """Send meshcat commands to every browser and keep the scene for late ones (the last
        command per path and kind: objects, properties, transforms, animation)."""
        packed = []
        with self._lock:
            for cmd in commands:
                data = umsgpack.packb(cmd)
                key = (cmd["type"], cmd.get("path", ""), cmd.get("property", ""))
                if cmd["type"] == "set_object":
                    # a new object replaces whatever was at that path
                    for old in [k for k in self._scene if k[1] == key[1]]:
                        del self._scene[old]
                self._scene.pop(key, None)
                self._scene[key] = data
                packed.append(data)
        self._post(self._meshcat_clients, packed, True)

    def publish_data(self, message: dict, reset: bool = False) -> None:
        """Send a JSON message to the page; `reset` starts a new history (a new run)."""
        text = json.dumps(finite_or_null(message), allow_nan=False)
        with self._lock:
            if reset:
                self._data = []
            self._data.append(text)
        self._post(self._data_clients, [text], False)

    def _post(self, clients, messages, binary):
        try:
            self._loop.call_soon_threadsafe(self._broadcast, clients, messages, binary)
        except RuntimeError:   # the server has stopped: nobody is listening any more
            pass

    def _broadcast(self, clients, messages, binary):
        for client in list(clients):
            for message in messages:
                if not _send(client, message, binary):
                    clients.discard(client)
                    break
        if clients:
            self._connected.set()

    def _scene_snapshot(self) -> list[bytes]:
        self._connected.set()
        with self._lock:
            order = {"set_object": 0, "set_property": 1, "set_transform": 2, "set_animation": 3}
            return [v for k, v in sorted(self._scene.items(), key=lambda kv: order.get(kv[0][0], 4))]

    def _data_snapshot(self) -> list[str]:
        with self._lock:
            return list(self._data)

    def wait_for_browser(self, timeout: float) -> bool:
        """Block until a browser has connected (or `timeout` s); True if one did."""
        return self._connected.wait(timeout)
