"""The studio's web server: a Starlette app, its security checks, and :func:`serve`.

Routes (JSON unless said otherwise; every path is relative to the root):

- ``GET /``, ``GET /static/...``: the page and its scripts (package data, nothing external).
- ``GET /api/info``: version, root, the file given on the command line, examples.
- ``GET /api/files?path=``, ``GET /api/file?path=``, ``POST /api/file`` (save, save as),
  ``GET /api/default``: the embedded default experiment.
- ``POST /api/validate``, ``POST /api/set`` (slider edits), ``POST /api/resolved``.
- ``POST /api/derive``, ``POST /api/grow``: computed in the interactive worker; a newer request
  of the same ``channel`` supersedes an older one; ``POST /api/cancel`` cancels a channel.
- ``POST /api/run`` starts a run job; ``GET /api/jobs/{id}/events`` streams its progress
  (server-sent events); ``GET /api/jobs/{id}/result``; ``POST /api/jobs/{id}/cancel``.
- ``GET /api/open?path=``: a run directory, study or evolution folder; ``POST /api/replay``
  starts the job that recomputes a run's mass positions; ``POST /api/study/experiment``.

Security (docs/studio.md): requests whose Host header is not one of the server's own names are
refused (DNS rebinding); a POST must be JSON and, when it has an Origin, come from the page's
own origin (no cross-site requests); file access is confined to the root (:mod:`.files`);
no endpoint evaluates code (grammars are parsed by lmorph's own expression compiler).
User errors answer 400 with ``{"errors": [{message, key, line}]}``; bugs answer 500 with a
one-line message and print the traceback on the server's terminal only.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import json
import socket
import sys
import time
import traceback
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response, StreamingResponse
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from lmorph.errors import LmorphError
from lmorph.studio import core
from lmorph.studio.files import MAX_TEXT_BYTES, PathError, Root
from lmorph.studio.worker import Cancelled, InternalError, Job, UserError, Worker

STATIC = Path(__file__).parent / "static"
#: A running interactive job superseded by a newer one is stopped after this many seconds.
SUPERSEDE_AFTER_S = 2.0
#: Finished run jobs kept for their result.
KEEP_JOBS = 8

CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data: blob:; connect-src 'self'; font-src 'self'; object-src 'none'; "
    "base-uri 'none'; frame-ancestors 'none'; form-action 'none'"
)


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (127.0.0.0/8, ::1, localhost)."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def own_names(host: str) -> set[str]:
    """The host names a request to this server may carry (without the port)."""
    names = {"localhost", "127.0.0.1", "[::1]"}
    h = host.strip("[]")
    names.add(f"[{h}]" if ":" in h else h.lower())
    if not is_loopback(host):
        try:
            wildcard = ipaddress.ip_address(h).is_unspecified
        except ValueError:
            wildcard = False
        if wildcard:
            hostname = socket.gethostname()
            names.update({hostname.lower(), socket.getfqdn().lower()})
            with contextlib.suppress(OSError):
                for info in socket.getaddrinfo(hostname, None):
                    addr = info[4][0]
                    if isinstance(addr, str):  # not the (int, bytes) of an unsupported family
                        names.add(f"[{addr}]" if ":" in addr else addr)
    return names


class Guard:
    """ASGI middleware: Host header, origin and content-type checks, security headers."""

    def __init__(self, app: Any, names: set[str], port_ref: dict[str, int]) -> None:
        self.app = app
        self.names = names
        self.port_ref = port_ref

    def allowed_host(self, value: str) -> bool:
        port = self.port_ref.get("port")
        host, sep, p = value.rpartition(":")
        if not sep or host == "" or (value.startswith("[") and not host.endswith("]")):
            host, p = value, ""
        if p and port is not None and p != str(port):
            return False
        if not p and port not in (80, None):
            return False
        return host.lower() in self.names

    def allowed_origin(self, origin: str) -> bool:
        scheme, sep, rest = origin.partition("://")
        return bool(sep) and scheme == "http" and self.allowed_host(rest)

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        host = headers.get("host", "")
        problem = None
        if not self.allowed_host(host):
            problem = (403, f"refused: Host {host!r} is not this server (DNS rebinding guard)")
        elif scope["type"] == "http" and scope["method"] not in ("GET", "HEAD"):
            origin = headers.get("origin")
            ctype = headers.get("content-type", "").split(";")[0].strip().lower()
            if origin is not None and not self.allowed_origin(origin):
                problem = (403, f"refused: cross-origin request from {origin!r}")
            elif ctype != "application/json":
                problem = (415, "refused: requests must be JSON (application/json)")
        if problem is not None:
            body = json.dumps({"errors": [{"message": problem[1], "line": None}]}).encode()
            await send(
                {
                    "type": "http.response.start",
                    "status": problem[0],
                    "headers": [
                        (b"content-type", b"application/json"),
                        (b"content-length", str(len(body)).encode()),
                    ],
                }
            )
            await send({"type": "http.response.body", "body": body})
            return

        async def send_with_headers(message: dict) -> None:
            if message["type"] == "http.response.start":
                extra = [
                    (b"content-security-policy", CSP.encode()),
                    (b"x-content-type-options", b"nosniff"),
                    (b"x-frame-options", b"DENY"),
                    (b"referrer-policy", b"no-referrer"),
                    (b"cache-control", b"no-store"),
                ]
                message = {**message, "headers": [*message.get("headers", []), *extra]}
            await send(message)

        await self.app(scope, receive, send_with_headers)


def _errors(status: int, errors: list[dict[str, Any]]) -> JSONResponse:
    return JSONResponse({"errors": errors}, status_code=status)


def _user_error(exc: LmorphError, text: str | None = None, source: str | None = None) -> Response:
    status = exc.status if isinstance(exc, PathError) else 400
    return _errors(status, core.error_list(str(exc), text, source))


class Studio:
    """The application state: the root, the workers, the jobs."""

    def __init__(self, root: Root, initial: str | None = None) -> None:
        self.root = root
        self.initial = initial
        self.interactive = Worker("interactive")
        self.runner = Worker("run")
        self.jobs: dict[str, Job] = {}

    # ---------------------------------------------------------------- helpers
    async def body(self, request: Request) -> dict[str, Any]:
        try:
            data = await request.json()
        except (ValueError, UnicodeDecodeError):
            raise PathError("the request body is not JSON", 400) from None
        if not isinstance(data, dict):
            raise PathError("the request body must be a JSON object", 400)
        return data

    @staticmethod
    def doc(data: dict[str, Any]) -> tuple[str, str, int | None]:
        text, seed = data.get("text"), data.get("seed")
        source = data.get("source") or "untitled.toml"
        if not isinstance(text, str):
            raise PathError("text: must be a string", 400)
        if len(text) > MAX_TEXT_BYTES:
            raise PathError(f"text: longer than {MAX_TEXT_BYTES // 2**20} MiB", 413)
        if not isinstance(source, str) or len(source) > 500:
            raise PathError("source: must be a short string", 400)
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
            raise PathError("seed: must be an integer or null", 400)
        return text, source, seed

    def keep(self, job: Job) -> None:
        self.jobs[job.id] = job
        done = [j for j in self.jobs.values() if j.state in ("done", "error", "cancelled")]
        for old in done[:-KEEP_JOBS]:
            self.jobs.pop(old.id, None)

    async def compute(self, worker: Worker, job: Job) -> Response:
        """Run an interactive job and answer with its result."""
        worker.cancel_channel(job.channel, SUPERSEDE_AFTER_S)
        try:
            result = await worker.run(job)
        except Cancelled:
            return JSONResponse({"cancelled": True}, status_code=409)
        except UserError as exc:
            return _errors(400, exc.errors)
        except InternalError as exc:
            return _errors(500, [{"message": f"internal error: {exc}", "line": None}])
        return Response(result, media_type="application/json")

    # ---------------------------------------------------------------- routes
    async def index(self, request: Request) -> Response:
        return FileResponse(STATIC / "index.html", media_type="text/html")

    async def info(self, request: Request) -> Response:
        from lmorph import __version__

        examples: list[str] = []
        ex = self.root.path / "examples"
        if ex.is_dir() and self.root.inside(ex):
            for p in sorted(ex.rglob("*.toml")):
                if self.root.inside(p) and not any(s.startswith(".") for s in p.parts):
                    examples.append(self.root.rel(p))
        return JSONResponse(
            {
                "version": __version__,
                "root": str(self.root.path),
                "initial": self.initial,
                "examples": examples[:200],
            }
        )

    async def files(self, request: Request) -> Response:
        rel = request.query_params.get("path", "")
        return JSONResponse(await run_in_threadpool(self.root.listdir, rel, core.folder_kind))

    async def file_get(self, request: Request) -> Response:
        rel = request.query_params.get("path", "")
        text = await run_in_threadpool(self.root.read_text, rel)
        return JSONResponse({"path": self.root.rel(self.root.resolve(rel)), "text": text})

    async def file_put(self, request: Request) -> Response:
        data = await self.body(request)
        path = await run_in_threadpool(
            self.root.write_text,
            data.get("path"),
            data.get("text"),
            overwrite=bool(data.get("overwrite")),
        )
        return JSONResponse({"path": path})

    async def default(self, request: Request) -> Response:
        return JSONResponse({"text": core.default_text(), "source": "paper.toml"})

    async def validate(self, request: Request) -> Response:
        text, source, _ = self.doc(await self.body(request))
        return JSONResponse(await run_in_threadpool(core.validate, text, source))

    async def set_value(self, request: Request) -> Response:
        data = await self.body(request)
        text, _, _ = self.doc(data)
        key, value = data.get("key"), data.get("value")
        if not isinstance(key, str):
            raise PathError("key: must be a string", 400)
        return JSONResponse({"text": await run_in_threadpool(core.set_value, text, key, value)})

    async def resolved(self, request: Request) -> Response:
        text, source, seed = self.doc(await self.body(request))
        try:
            out = await run_in_threadpool(core.resolved_toml, text, source, seed)
        except LmorphError as exc:
            return _user_error(exc, text, source)
        return JSONResponse({"text": out})

    async def derive(self, request: Request) -> Response:
        text, source, seed = self.doc(await self.body(request))
        job = Job("derive", {"text": text, "source": source, "seed": seed}, channel="derive")
        return await self.compute(self.interactive, job)

    async def grow(self, request: Request) -> Response:
        data = await self.body(request)
        text, source, seed = self.doc(data)
        bseed = data.get("baseline_seed")
        if bseed is not None and (isinstance(bseed, bool) or not isinstance(bseed, int)):
            raise PathError("baseline_seed: must be an integer or null", 400)
        kwargs = {
            "text": text,
            "source": source,
            "seed": seed,
            "baselines": bool(data.get("baselines")),
            "baseline_seed": bseed,
        }
        return await self.compute(self.interactive, Job("grow", kwargs, channel="grow"))

    async def cancel(self, request: Request) -> Response:
        data = await self.body(request)
        channel = data.get("channel")
        if channel == "run":
            for job in list(self.runner.queue):
                self.runner.cancel(job)
        else:
            self.interactive.cancel_channel(str(channel), 0.0)
        return JSONResponse({"ok": True})

    async def run(self, request: Request) -> Response:
        data = await self.body(request)
        text, source, seed = self.doc(data)
        out = data.get("out")
        out_path = None
        if out not in (None, ""):
            out_path = await run_in_threadpool(self.run_dir, out)
        try:  # refuse a bad file at once, with its lines
            await run_in_threadpool(core.build, text, source, seed)
        except LmorphError as exc:
            return _user_error(exc, text, source)
        kwargs = {
            "text": text,
            "source": source,
            "seed": seed,
            "out": None if out_path is None else str(out_path),
            "out_label": None if out_path is None else self.root.rel(out_path),
            "gif": bool(data.get("gif")),
        }
        return self.start(self.runner, Job("run", kwargs, channel="run"), supersede=True)

    def run_dir(self, rel: str) -> Path:
        p = self.root.output_dir(rel)
        if p.is_dir() and any(p.iterdir()) and core.folder_kind(p) != "run":
            raise PathError(f"{rel}: a folder that is not a run directory (choose another)", 409)
        return p

    def start(self, worker: Worker, job: Job, *, supersede: bool) -> Response:
        if supersede:
            for other in [*worker.queue, worker.job]:
                if other is not None and other.channel == job.channel:
                    worker.cancel(other)
        self.keep(job)

        async def go() -> None:
            with contextlib.suppress(Cancelled, UserError, InternalError):
                await worker.run(job)
            job.emit({"type": "end", "state": job.state, "errors": job.errors})

        job.task = asyncio.get_running_loop().create_task(go())  # type: ignore[attr-defined]
        return JSONResponse({"job": job.id})

    def job(self, request: Request) -> Job:
        job = self.jobs.get(request.path_params["id"])
        if job is None:
            raise PathError("no such job", 404)
        return job

    async def job_events(self, request: Request) -> Response:
        job = self.job(request)

        async def stream() -> AsyncIterator[bytes]:
            sent = 0
            yield b": lmorph studio job events\n\n"
            while True:
                while sent < len(job.events):
                    yield f"data: {json.dumps(job.events[sent])}\n\n".encode()
                    if job.events[sent]["type"] == "end":
                        return
                    sent += 1
                job.changed.clear()
                if sent < len(job.events):
                    continue
                try:
                    await asyncio.wait_for(job.changed.wait(), timeout=15.0)
                except TimeoutError:
                    yield b": keep-alive\n\n"
                if await request.is_disconnected():
                    return

        return StreamingResponse(stream(), media_type="text/event-stream")

    async def job_result(self, request: Request) -> Response:
        job = self.job(request)
        if job.state == "done" and job.result is not None:
            return Response(job.result, media_type="application/json")
        if job.state == "error":
            return _errors(400, job.errors or [])
        return JSONResponse({"state": job.state}, status_code=409)

    async def job_cancel(self, request: Request) -> Response:
        job = self.job(request)
        for worker in (self.runner, self.interactive):
            if job in worker.queue or worker.job is job:
                worker.cancel(job)
        return JSONResponse({"ok": True, "state": job.state})

    async def open(self, request: Request) -> Response:
        rel = request.query_params.get("path", "")
        path = self.root.resolve(rel)
        kind = await run_in_threadpool(core.folder_kind, path)
        name = self.root.rel(path)
        if kind == "run":
            data = await run_in_threadpool(core.open_run, path, name)
        elif kind == "study":
            data = await run_in_threadpool(core.open_study, path, name)
        elif kind == "evolution":
            data = await run_in_threadpool(core.open_evolution, path, name)
        else:
            raise PathError(f"{rel}: not a run directory, study or evolution folder", 404)
        return JSONResponse({"kind": kind, **data})

    async def replay(self, request: Request) -> Response:
        data = await self.body(request)
        path = self.root.resolve(data.get("path"))
        if core.folder_kind(path) != "run":
            raise PathError(f"{data.get('path')}: not a run directory", 404)
        job = Job("replay", {"path": path, "rel": self.root.rel(path)}, channel="replay")
        return self.start(self.runner, job, supersede=False)

    async def study_experiment(self, request: Request) -> Response:
        data = await self.body(request)
        path = self.root.resolve(data.get("path"))
        variant, seed = data.get("variant"), data.get("seed")
        if not isinstance(variant, str) or isinstance(seed, bool) or not isinstance(seed, int):
            raise PathError("variant and seed are needed", 400)
        rel = self.root.rel(path)
        out = await run_in_threadpool(core.study_experiment, path, rel, variant, seed)
        return JSONResponse(out)


def create_app(
    root: str | Path, *, initial: str | None = None, host: str = "127.0.0.1", port: int = 8765
) -> tuple[Starlette, dict[str, int]]:
    """The ASGI application (wrapped in its :class:`Guard`) and the port cell the guard checks
    (set it when the port is known)."""
    studio = Studio(Root(root), initial)

    def wrap(fn: Any) -> Any:
        async def endpoint(request: Request) -> Response:
            try:
                return await fn(request)
            except LmorphError as exc:
                return _user_error(exc)
            except Exception as exc:
                traceback.print_exc(file=sys.stderr)
                msg = f"internal error ({type(exc).__name__}); see the studio's terminal"
                return _errors(500, [{"message": msg, "line": None}])

        return endpoint

    s = studio
    routes = [
        Route("/", wrap(s.index)),
        Route("/api/info", wrap(s.info)),
        Route("/api/files", wrap(s.files)),
        Route("/api/file", wrap(s.file_get), methods=["GET"]),
        Route("/api/file", wrap(s.file_put), methods=["POST"]),
        Route("/api/default", wrap(s.default)),
        Route("/api/validate", wrap(s.validate), methods=["POST"]),
        Route("/api/set", wrap(s.set_value), methods=["POST"]),
        Route("/api/resolved", wrap(s.resolved), methods=["POST"]),
        Route("/api/derive", wrap(s.derive), methods=["POST"]),
        Route("/api/grow", wrap(s.grow), methods=["POST"]),
        Route("/api/cancel", wrap(s.cancel), methods=["POST"]),
        Route("/api/run", wrap(s.run), methods=["POST"]),
        Route("/api/jobs/{id}/events", wrap(s.job_events)),
        Route("/api/jobs/{id}/result", wrap(s.job_result)),
        Route("/api/jobs/{id}/cancel", wrap(s.job_cancel), methods=["POST"]),
        Route("/api/open", wrap(s.open)),
        Route("/api/replay", wrap(s.replay), methods=["POST"]),
        Route("/api/study/experiment", wrap(s.study_experiment), methods=["POST"]),
        Mount("/static", StaticFiles(directory=STATIC), name="static"),
    ]

    @contextlib.asynccontextmanager
    async def lifespan(app: Starlette) -> AsyncIterator[None]:
        studio.interactive.start()
        studio.runner.start()
        try:
            yield
        finally:
            studio.interactive.stop()
            studio.runner.stop()

    app = Starlette(routes=routes, lifespan=lifespan)
    app.state.studio = studio
    port_ref = {"port": port}
    return Guard(app, own_names(host), port_ref), port_ref  # type: ignore[return-value]


def url_for(host: str, port: int) -> str:
    h = host.strip("[]")
    return f"http://[{h}]:{port}/" if ":" in h else f"http://{h}:{port}/"


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on host:port (port 0: a free one); LmorphError when it cannot."""
    from lmorph.errors import ConfigError

    try:
        infos = socket.getaddrinfo(host.strip("[]"), port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise ConfigError(f"--host {host}: cannot resolve: {exc.strerror}") from None
    family, _, _, _, addr = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(addr)
        sock.listen(64)
    except OSError as exc:
        sock.close()
        raise ConfigError(
            f"cannot listen on {host}:{port}: {exc.strerror} (try another --port, or --port 0)"
        ) from None
    sock.set_inheritable(True)
    return sock


def serve(
    file: str | None,
    *,
    host: str = "127.0.0.1",
    port: int = 8765,
    root: str = ".",
    browser: bool = True,
) -> int:
    """``lmorph studio``: check the arguments, bind, print the URL, open the browser, serve."""
    import uvicorn

    from lmorph.errors import ConfigError

    r = Root(root)
    initial = None
    if file is not None:
        p = Path(file).resolve()
        if not p.exists():
            raise ConfigError(f"{file}: no such file or folder")
        if not r.inside(p):
            raise ConfigError(f"{file}: outside the root {r.path} (give --root)")
        initial = r.rel(p)
    if port < 0 or port > 65535:
        raise ConfigError(f"--port {port}: must be 0..65535")
    sock = bind(host, port)
    actual = sock.getsockname()[1]
    app, port_ref = create_app(r.path, initial=initial, host=host, port=actual)
    port_ref["port"] = actual
    url = url_for(host, actual)
    print(f"lmorph studio: {url}", flush=True)
    if not is_loopback(host):
        print(
            f"lmorph studio: warning: listening on {host}, reachable from other machines; "
            f"anyone who can reach it can read and write files under {r.path}",
            file=sys.stderr,
            flush=True,
        )
    print(f"root {r.path}; Ctrl-C stops the studio", flush=True)
    config = uvicorn.Config(
        app, log_level="warning", access_log=False, lifespan="on", timeout_graceful_shutdown=3
    )
    server = uvicorn.Server(config)
    if browser:
        local = url if is_loopback(host) else url_for("127.0.0.1", actual)

        def open_browser() -> None:
            import webbrowser

            for _ in range(100):
                if server.started:
                    break
                time.sleep(0.05)
            with contextlib.suppress(Exception):
                webbrowser.open(local)

        import threading

        threading.Thread(target=open_browser, daemon=True).start()
    try:
        server.run(sockets=[sock])
    finally:
        sock.close()
    return 0
