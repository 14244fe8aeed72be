"""The studio's web server (aiohttp): the page, its pictures and a small JSON API over one :class:`Session`.

Bound to 127.0.0.1 only. Every request must carry the session's token (``?token=``
or the ``X-Studio-Token`` header; compared in constant time), else 403. The page's
own files are read once at start from ``studio/static`` and served by exact name;
nothing else on disk is served. Request bodies are limited (``max_body``, 413
beyond). The heavy work (resolving a stroke, rendering) runs in a worker thread
under the session's lock, so the event loop keeps answering.

API (JSON bodies and answers): ``GET /api/state``; ``GET /api/view.png``, ``/api/map.png``,
``/api/preview.png?frame=&rig=&tilt=…``; ``POST /api/stroke``, ``undo``, ``redo``, ``clear``, ``remove``,
``noise``, ``camera``, ``keys``, ``save``, ``import``.
"""
from __future__ import annotations

import asyncio
import json
import os
import secrets
import socket
import time
from importlib import resources

from aiohttp import web

from .errors import StudioError, StudioInputError
from .session import Session, key_json, parse_stroke

__all__ = ["make_app", "Server", "STATIC", "MAX_BODY"]

MAX_BODY = 4 << 20  # a long pen stroke is ~100 kB of JSON; an imported spec or script far less
_TYPES = {".html": "text/html", ".js": "text/javascript", ".css": "text/css", ".png": "image/png"}
_TOKEN = web.AppKey("token", str)
_STATE = web.AppKey("studio", object)


def _static() -> dict[str, tuple[bytes, str]]:
    out = {}
    for entry in resources.files("studio").joinpath("static").iterdir():
        ext = os.path.splitext(entry.name)[1]
        if entry.is_file() and ext in _TYPES:
            out[entry.name] = (entry.read_bytes(), _TYPES[ext])
    return out


STATIC = _static()


class _Studio:
    """What the handlers share: the session, the save folder, the cached pictures."""

    def __init__(self, session: Session, folder: str):
        self.session = session
        self.folder = folder
        self.views: dict[int, tuple[int, bytes]] = {}  # scale → (revision, PNG)
        self.timings: dict[str, float] = {}

    def view_png(self, scale: int = 1) -> bytes:
        """The view as PNG; ``scale`` 2 renders a quarter of the pixels (the quick picture after a stroke)."""
        from dataclasses import replace

        from .png import encode_png
        from .views import render_view

        with self.session.lock:
            rev = self.session.revision
            got = self.views.get(scale)
            if got is not None and got[0] == rev:
                return got[1]
            cam = self.session.camera
            if scale > 1:
                cam = replace(cam, width=max(1, cam.width // scale), height=max(1, cam.height // scale))
            t0 = time.perf_counter()
            pixels = render_view(self.session.heightfield(), cam)
            t1 = time.perf_counter()
            data = encode_png(pixels)
            tag = "" if scale == 1 else f"_{scale}"
            self.timings.update({f"render{tag}_s": t1 - t0, f"encode{tag}_s": time.perf_counter() - t1})
            self.views[scale] = (rev, data)
            return data


def _token_ok(request: web.Request) -> bool:
    given = request.query.get("token") or request.headers.get("X-Studio-Token") or ""
    return secrets.compare_digest(given.encode(), request.app[_TOKEN].encode())


@web.middleware
async def _guard(request: web.Request, handler):
    if not _token_ok(request):
        return web.Response(status=403, text="403: this studio page needs the token in the URL farm studio printed\n")
    try:
        response = await handler(request)
    except (StudioError, *_user_errors()) as exc:
        response = web.json_response({"error": str(exc)}, status=400)
    response.headers["Cache-Control"] = "no-store"
    response.headers["X-Content-Type-Options"] = "nosniff"
    response.headers["Referrer-Policy"] = "no-referrer"  # the token stays out of other sites' logs
    return response


def _user_errors() -> tuple[type[BaseException], ...]:
    from jobs.errors import SpecValidationError
    from terrain.errors import TerrainError
    from tgs.errors import TgsError

    return (TerrainError, TgsError, SpecValidationError)


async def _body(request: web.Request) -> dict:
    try:
        doc = await request.json()
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise StudioInputError("body", "expected a JSON object") from None
    if not isinstance(doc, dict):
        raise StudioInputError("body", "expected a JSON object")
    return doc


async def _work(fn, *args, **kw):
    return await asyncio.to_thread(fn, *args, **kw)


def _studio(request: web.Request) -> _Studio:
    return request.app[_STATE]


def _page(name: str):
    async def handler(request: web.Request) -> web.Response:
        data, kind = STATIC[name]  # the page names its own files with the token (URL-safe characters only)
        return web.Response(body=data.replace(b"__TOKEN__", request.app[_TOKEN].encode()), content_type=kind)
    return handler


async def _static_file(request: web.Request) -> web.Response:
    got = STATIC.get(request.match_info["name"])
    if got is None:
        raise web.HTTPNotFound(text="no such page file\n")
    return web.Response(body=got[0], content_type=got[1])


def _state(st: _Studio, **extra) -> web.Response:
    doc = st.session.state()
    doc["folder"] = st.folder
    doc.update(extra)
    return web.json_response(doc)


async def get_state(request):
    st = _studio(request)
    return await _work(lambda: _state(st))


async def get_view(request):
    st = _studio(request)
    scale = int(_query_number(request, "scale", 1, 1, 2))
    return web.Response(body=await _work(st.view_png, scale), content_type="image/png")


async def get_map(request):
    from .png import encode_png
    from .views import shaded_relief

    st = _studio(request)

    def make():
        with st.session.lock:
            return encode_png(shaded_relief(st.session.heightfield(), st.session.frame))
    return web.Response(body=await _work(make), content_type="image/png")


def _query_number(request, name: str, default: float, lo: float, hi: float) -> float:
    raw = request.query.get(name)
    if raw is None:
        return default
    try:
        v = float(raw)
    except ValueError:
        raise StudioInputError(name, f"expected a number, got {raw[:20]!r}") from None
    if not lo <= v <= hi:
        raise StudioInputError(name, f"expected {lo:g} to {hi:g}, got {v:g}")
    return v


async def get_preview(request):
    from .png import encode_png

    st = _studio(request)
    frame = int(_query_number(request, "frame", 0, 0, 1e6))
    rig = request.query.get("rig", "mono")
    kw = {"tilt": _query_number(request, "tilt", 0.0, -180, 180),
          "aperture": _query_number(request, "aperture", 180.0, 1, 360),
          "eye_separation": _query_number(request, "eye_separation", 30.0, 0, 1e5),
          "zero_parallax": _query_number(request, "zero_parallax", 2000.0, 1e-3, 1e7)}
    pixels = await _work(st.session.preview, frame, rig, **kw)
    return web.Response(body=encode_png(pixels), content_type="image/png")


async def post_stroke(request):
    st = _studio(request)
    stroke = parse_stroke(await _body(request))

    def run():
        t0 = time.perf_counter()
        edit = st.session.draw(stroke)
        t1 = time.perf_counter()
        st.view_png(2)  # the quick picture is ready when the answer arrives; the page asks for the full one next
        st.timings["resolve_s"] = t1 - t0
        return _state(st, kind=edit.kind, quick=True, timings=dict(st.timings))
    return await _work(run)


def _simple(method: str):
    async def handler(request):
        st = _studio(request)

        def run():
            done = getattr(st.session, method)()
            return _state(st, done=done is not False)
        return await _work(run)
    return handler


async def post_remove(request):
    st = _studio(request)
    doc = await _body(request)

    def run():
        st.session.remove(doc.get("index"))
        return _state(st)
    return await _work(run)


async def post_noise(request):
    st = _studio(request)
    doc = await _body(request)

    def run():
        s = st.session
        s.set_noise(bool(doc.get("enabled", s.noise_on)), doc.get("noise_strength", s.noise.noise_strength),
                    doc.get("terrain_strength", s.noise.terrain_strength), doc.get("seed", s.noise.seed))
        return _state(st)
    for k in ("noise_strength", "terrain_strength", "seed"):
        if k in doc and (isinstance(doc[k], bool) or not isinstance(doc[k], (int, float))):
            raise StudioInputError(f"noise.{k}", f"expected a number, got {doc[k]!r}")
    return await _work(run)


async def post_camera(request):
    st = _studio(request)
    doc = await _body(request)
    op = doc.get("op")
    args = doc.get("args", [])
    if not isinstance(args, list) or len(args) > 2:
        raise StudioInputError("args", "expected up to two numbers")

    def run():
        st.session.move(op, *args)
        return _state(st)
    return await _work(run)


async def post_keys(request):
    st = _studio(request)
    doc = await _body(request)
    keys = doc.get("keys", [])
    agl = doc.get("agl", 150.0)

    def run():
        s = st.session
        if isinstance(keys, list):  # a new key placed on the map comes without its altitude
            for k in keys:
                pos = k.get("position") if isinstance(k, dict) else None
                if isinstance(pos, list) and len(pos) == 3 and pos[2] is None \
                        and all(isinstance(v, (int, float)) for v in pos[:2]):
                    pos[2] = round(s.ground(pos[0], pos[1]) + float(agl), 2)
        s.set_plan(keys, doc.get("interpolation", "spline"), doc.get("constant_speed", False))
        return _state(st)
    return await _work(run)


async def post_save(request):
    from . import exports

    st = _studio(request)
    doc = await _body(request)

    def run():
        what, name = doc.get("what"), doc.get("name", "")
        written = exports.save(st.session, st.folder, what, name, fmt=str(doc.get("format", ".ter")),
                               view=doc.get("view") if isinstance(doc.get("view"), dict) else None)
        extra = {}
        if what in ("strokes", "spec"):
            extra["commands"] = exports.replay_commands(st.session, st.folder, name)
        return _state(st, written=written, **extra)
    return await _work(run)


async def post_import(request):
    from . import exports

    st = _studio(request)
    doc = await _body(request)
    kind, name, text = doc.get("kind"), str(doc.get("name", "import"))[:200], doc.get("text")
    if not isinstance(text, str):
        raise StudioInputError("text", "expected the file's text")

    def run():
        s = st.session
        spacing = float(s.base_hf.spacing)
        if kind == "tgs":
            keys, interp, const = exports.import_tgs(text, name, spacing), s.plan.interpolation, s.plan.constant_speed
        elif kind == "spec":
            keys, interp, const = exports.import_spec(text, name, st.folder, spacing)
        else:
            raise StudioInputError("kind", f"expected tgs or spec, got {kind!r}")
        s.set_plan([key_json(k) for k in keys], interp, const)
        return _state(st, imported=len(keys))
    return await _work(run)


def make_app(session: Session, folder: str, token: str, *, max_body: int = MAX_BODY) -> web.Application:
    app = web.Application(middlewares=[_guard], client_max_size=max_body)
    app[_TOKEN] = token
    app[_STATE] = _Studio(session, os.path.realpath(folder))
    app.router.add_get("/", _page("index.html"))
    app.router.add_get("/static/{name}", _static_file)
    app.router.add_get("/api/state", get_state)
    app.router.add_get("/api/view.png", get_view)
    app.router.add_get("/api/map.png", get_map)
    app.router.add_get("/api/preview.png", get_preview)
    app.router.add_post("/api/stroke", post_stroke)
    for name in ("undo", "redo", "clear"):
        app.router.add_post(f"/api/{name}", _simple(name))
    app.router.add_post("/api/remove", post_remove)
    app.router.add_post("/api/noise", post_noise)
    app.router.add_post("/api/camera", post_camera)
    app.router.add_post("/api/keys", post_keys)
    app.router.add_post("/api/save", post_save)
    app.router.add_post("/api/import", post_import)
    return app


class Server:
    """The app on 127.0.0.1 and a free port (or ``port``), in this thread's event loop or a thread of its own.

    Example
    -------
    >>> s = Session.flat(size=17, cell=10.0, view=(32, 18))
    >>> srv = Server(s, ".").start_in_thread()
    >>> srv.url.startswith("http://127.0.0.1:") and "token=" in srv.url
    True
    >>> srv.stop()
    """

    def __init__(self, session: Session, folder: str, *, port: int = 0, token: str | None = None,
                 max_body: int = MAX_BODY):
        if not os.path.isdir(folder):
            raise StudioInputError("folder", f"not a folder: {folder}")
        self.token = token or secrets.token_urlsafe(24)
        self.folder = os.path.realpath(folder)
        self.app = make_app(session, folder, self.token, max_body=max_body)
        self.session = session
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind(("127.0.0.1", int(port)))
            self.sock.listen(128)  # connections wait in the backlog until the loop serves them
        except OSError as exc:
            self.sock.close()
            raise StudioInputError("port", f"cannot listen on 127.0.0.1:{port}: {exc.strerror or exc}") from None
        self.port = self.sock.getsockname()[1]
        self.base = f"http://127.0.0.1:{self.port}"
        self.url = f"{self.base}/?token={self.token}"
        self._loop: asyncio.AbstractEventLoop | None = None
        self._runner: web.AppRunner | None = None
        self._thread = None

    @property
    def timings(self) -> dict[str, float]:
        """Seconds the last stroke took to resolve (``resolve_s``), render (``render_s``, ``render_2_s`` for the
        quick view) and encode."""
        return dict(self.app[_STATE].timings)

    async def start(self) -> None:
        self._runner = web.AppRunner(self.app, access_log=None)
        await self._runner.setup()
        await web.SockSite(self._runner, self.sock).start()

    async def close(self) -> None:
        if self._runner is not None:
            await self._runner.cleanup()

    def serve_forever(self) -> None:
        """Serve until interrupted (Ctrl-C)."""
        async def main():
            await self.start()
            try:
                await asyncio.Event().wait()
            finally:
                await self.close()
        try:
            asyncio.run(main())
        except KeyboardInterrupt:
            pass

    def start_in_thread(self) -> "Server":
        """Serve from a daemon thread (tests, benchmarks); :meth:`stop` ends it."""
        import threading

        ready = threading.Event()

        def run():
            self._loop = asyncio.new_event_loop()
            self._loop.run_until_complete(self.start())
            ready.set()
            self._loop.run_forever()
            self._loop.run_until_complete(self.close())
            self._loop.close()

        self._thread = threading.Thread(target=run, name="studio-server", daemon=True)
        self._thread.start()
        ready.wait(30)
        return self

    def stop(self) -> None:
        if self._loop is not None and self._thread is not None:
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(30)
            self._thread = None
