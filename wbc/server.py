"""The browser view's server: meshcat's viewer and wbc's page, on 127.0.0.1, in this process.

wbc does not start meshcat's own server (it listens on every address and outlives its parent
when that dies by SIGTERM). This one is a tornado application on a thread of the calling
process, so it stops with it: nothing is left holding a port.

    GET  /              the page viz/index.html: meshcat viewer + image planes + error curve
    GET  /viz/...       the page's assets (viz/)
    GET  /static/...    meshcat's viewer files, from its wheel (main.min.js, index.html)
    WS   /ws/meshcat    meshcat commands (msgpack), the scene replayed to every new browser
    WS   /ws/data       JSON messages for the image planes and the curve (see wbc.view)

It binds `host` (127.0.0.1 unless the user asks otherwise) and, if `port` is taken, the next
free one; `url` is the address actually served.
"""

from __future__ import annotations

import asyncio
import json
import logging
import socket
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
from .resources import shipped_dir

PORT_ATTEMPTS = 100
logging.getLogger("tornado.access").setLevel(logging.ERROR)   # no line per request on stderr


class _Socket(tornado.websocket.WebSocketHandler):
    """A browser's websocket: on opening it gets what was published so far, then every update."""

    binary = False

    def initialize(self, server: "ViewServer"):
        self.server = server

    def clients(self) -> set:
        raise NotImplementedError

    def backlog(self) -> list:
        raise NotImplementedError

    def open(self):
        self.clients().add(self)
        for message in self.backlog():
            _send(self, message, self.binary)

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


class _Page(tornado.web.RequestHandler):
    def initialize(self, path: Path):
        self.path = path

    def get(self):
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.set_header("Cache-Control", "no-store")
        self.write(self.path.read_bytes())


def _send(client, message, binary: bool) -> bool:
    """Write to a websocket; False if it has closed (a browser tab went away)."""
    try:
        future = client.write_message(message, binary=binary)
    except tornado.websocket.WebSocketClosedError:
        return False
    future.add_done_callback(lambda f: f.exception())   # a close mid-write is not an error
    return True


def _bind(host: str, port: int) -> tuple[list[socket.socket], int]:
    """Sockets bound to (host, port), or to the next free port after it."""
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
            (r"/", _Page, {"path": viz / "index.html"}),
            (r"/viz/(.*)", tornado.web.StaticFileHandler, {"path": str(viz)}),
            (r"/static/(.*)", tornado.web.StaticFileHandler, {"path": VIEWER_ROOT, "default_filename": "index.html"}),
            (r"/ws/meshcat", _MeshcatSocket, {"server": self}),
            (r"/ws/data", _DataSocket, {"server": self}),
        ], websocket_ping_interval=10)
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
                client.close()
            await self._http.close_all_connections()
            self._loop.stop()

        asyncio.run_coroutine_threadsafe(shutdown(), self._loop)
        self._thread.join(timeout=5)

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
        text = json.dumps(message)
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
