"""The browser view's server: meshcat's viewer and wbc's page, on 127.0.0.1, in this process.

wbc does not start meshcat's own server (it listens on every address and outlives its parent
when that dies by SIGTERM). This one is a tornado application on a thread of the calling
process, so it stops with it: nothing is left holding a port. ::

    GET  /                   the page viz/index.html: meshcat viewer + image planes + error curve
    GET  /viz/wbc.js, .css   the page's assets (nothing else of viz/ is served)
    GET  /static/main.min.js meshcat's viewer, from its wheel
    WS   /ws/meshcat         meshcat commands (msgpack), the scene replayed to every new browser
    WS   /ws/data            JSON messages for the image planes and the curve (see wbc.app.view)

It binds `host` (127.0.0.1 unless the user asks otherwise) and, if `port` is taken, the next
free one; `url` is the address actually served.

What a hostile page or client cannot do: a request whose Host header names neither an IP
address, nor localhost, nor the `host` given is refused (403: a page of another site that
resolves its name to 127.0.0.1 cannot read the view); at most MAX_CONNECTIONS HTTP connections
open at once (one past it is closed as it is accepted, one line on stderr per burst of them: a
flood of idle connections cannot take the files the run needs to write its log); at most
MAX_CLIENTS browsers per socket;
updates go out coalesced, at most once a frame (FRAME_SECONDS); a browser more than
BEHIND_BYTES behind gets no frames and is cut off after STALL_SECONDS, or at once past its
backlog + MAX_PENDING_BYTES (one that never reads cannot grow the server); messages from
browsers are ignored, the first with one line on stderr and the rest counted (one line when the
browser goes); `stop` returns within about STOP_SECONDS
whatever the clients do. Everything logged is escaped to one printable line (a request path
cannot write to the terminal).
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
import time
from collections import OrderedDict
from pathlib import Path

import tornado.httpserver
import tornado.netutil
import tornado.web
import tornado.websocket
import umsgpack
from meshcat.servers.zmqserver import VIEWER_ROOT

from ..base.errors import InputError
from ..base.jsonio import finite_or_null
from ..base.resources import shipped_dir
from ..base.text import one_line

PORT_ATTEMPTS = 100
MAX_CONNECTIONS = 128             # HTTP connections open at once (the websockets: MAX_CLIENTS each)
MAX_CLIENTS = 16                  # browsers per websocket endpoint
MAX_PENDING_BYTES = 16 << 20      # what a browser may lag behind, beyond the scene sent on opening
BEHIND_BYTES = 1 << 20            # a browser with more unflushed is skipped (its frames dropped) ...
STALL_SECONDS = 10.0              # ... and cut off if it stays behind that long
FRAME_SECONDS = 1 / 60            # at most one flush of updates to the browsers per frame
MAX_HISTORY = 5000                # data messages kept for a browser that opens the page late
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
    behind_since = None   # time.monotonic() when `pending` last rose above BEHIND_BYTES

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

    ignored = 0   # messages from this browser, ignored (the first is logged, the rest counted)

    def on_message(self, message):
        self.ignored += 1
        if self.ignored == 1:
            print(one_line(f"wbc view: ignored a {len(message)}-byte message from {self.request.remote_ip} on "
                           f"{self.request.path} (the view only sends; more are counted, not logged)"),
                  file=sys.stderr, flush=True)

    def on_close(self):
        self.clients().discard(self)
        if self.ignored > 1:
            print(one_line(f"wbc view: ignored {self.ignored} messages in all from {self.request.remote_ip} on "
                           f"{self.request.path}"), file=sys.stderr, flush=True)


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


def _batch(texts: list[str]) -> str:
    """Data messages (JSON texts) as one: {"type": "batch", "messages": [...]} (viz/wbc.js)."""
    return '{"type": "batch", "messages": [' + ", ".join(texts) + "]}"


def _cut(client) -> None:
    """Close a browser's connection at once (no closing handshake with a client that may not read)."""
    if client.ws_connection is not None:
        client.ws_connection._abort()


def _behind(client) -> bool:
    """Whether the browser has too much unflushed to be sent more now (its frames are dropped);
    one that stays behind for STALL_SECONDS is cut off."""
    if client.pending <= BEHIND_BYTES:
        client.behind_since = None
        return False
    now = time.monotonic()
    if client.behind_since is None:
        client.behind_since = now
    elif now - client.behind_since > STALL_SECONDS:
        _cut(client)
    return True


def _send(client, message, binary: bool) -> bool:
    """Write to a websocket; False if it has closed (a browser tab went away) or has fallen
    too far behind (more than its allowance unflushed), in which case it is cut off."""
    if client.pending + len(message) > client.allowance:
        _cut(client)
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


class _CappedHTTPServer(tornado.httpserver.HTTPServer):
    """tornado's HTTPServer with at most MAX_CONNECTIONS connections open (module doc)."""

    def initialize(self, *args, **kwargs):
        super().initialize(*args, **kwargs)
        self.open_connections, self.refused, self._burst = 0, 0, False

    def handle_stream(self, stream, address):
        if self.open_connections >= MAX_CONNECTIONS:
            stream.close()   # its file is given back at once
            self.refused += 1
            if not self._burst:
                self._burst = True
                print(f"wbc view: {MAX_CONNECTIONS} connections open: refusing more until one closes", file=sys.stderr,
                      flush=True)
            return
        self._burst = False
        self.open_connections += 1
        super().handle_stream(stream, address)

    def on_close(self, server_conn):   # the connection ended (or became a websocket, counted on its own)
        self.open_connections -= 1
        super().on_close(server_conn)


class ViewServer:
    """Serve the view on a background thread; publish scene commands and data from any thread."""

    def __init__(self, host: str = "127.0.0.1", port: int = 7000):
        self.host = host
        self._lock = threading.Lock()
        self._scene: OrderedDict[tuple, bytes] = OrderedDict()
        self._data: list[str] = []
        self._dirty: dict[tuple, None] = {}   # scene keys published since the last flush, in order
        self._outbox: list[str] = []          # data messages published since the last flush
        self._unsent = 0                      # how many of _data's last messages are in _outbox
        self._flush_pending = False
        self._last_flush = 0.0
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
        self._http = _CappedHTTPServer(app, idle_connection_timeout=60.0)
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
                _cut(client)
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
        command per path and kind: objects, properties, transforms, animation). Commands
        published faster than the browsers are served coalesce: each flush sends the latest
        command per key (frames are dropped, the scene is never stale)."""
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
                self._dirty.pop(key, None)
                self._dirty[key] = None
            self._schedule()

    def publish_data(self, message: dict, reset: bool = False) -> None:
        """Send a JSON message to the page; `reset` starts a new history (a new run: the old
        run's messages not yet sent are dropped, the page starts over). A late browser gets the
        history's first message and its last MAX_HISTORY - 1, each once: those already flushed
        when it opens, then the rest with the next flush."""
        text = json.dumps(finite_or_null(message), allow_nan=False)
        with self._lock:
            if reset:
                self._data, self._outbox, self._unsent = [], [], 0
            self._data.append(text)
            if len(self._data) > MAX_HISTORY:
                del self._data[1:len(self._data) - MAX_HISTORY + 1]
            self._outbox.append(text)
            self._unsent = min(self._unsent + 1, len(self._data))
            self._schedule()

    def _schedule(self) -> None:
        """(With the lock held.) At most one flush pending on the loop, at most one a frame
        (FRAME_SECONDS), whatever the rate of publishing: the loop's queue cannot grow with it."""
        if self._flush_pending:
            return
        delay = max(0.0, self._last_flush + FRAME_SECONDS - time.monotonic())
        try:
            self._loop.call_soon_threadsafe(self._loop.call_later, delay, self._flush)
            self._flush_pending = True
        except RuntimeError:   # the server has stopped: nobody is listening any more
            pass

    def _flush(self) -> None:
        with self._lock:
            self._flush_pending = False
            self._last_flush = time.monotonic()
            scene = [self._scene[k] for k in self._dirty if k in self._scene]
            self._dirty.clear()
            data, self._outbox, self._unsent = self._outbox, [], 0
        self._broadcast(self._meshcat_clients, scene, True)
        if data:
            self._broadcast(self._data_clients, [_batch(data)], False)

    def _broadcast(self, clients, messages, binary):
        for client in list(clients):
            if _behind(client):
                continue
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
        """A browser's history when it opens: what was flushed already (the rest comes with the
        next flush, which sends the outbox to every browser: sent here too, it would come twice)."""
        with self._lock:
            sent = self._data[:len(self._data) - self._unsent]
            return [_batch(sent)] if sent else []

    def wait_for_browser(self, timeout: float) -> bool:
        """Block until a browser has connected (or `timeout` s); True if one did."""
        return self._connected.wait(timeout)
