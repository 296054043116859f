"""The studio's web server: a Starlette app, its security checks, and :func:`serve`.

Routes (JSON unless said otherwise; every path is relative to the root):

- ``GET /``, ``GET /static/...``: the page and its scripts (package data, nothing external).
- ``GET /api/info``: version, root, the file given on the command line, examples.
- ``GET /api/tasks``: the tasks a run can be (the registry's single-run tasks and the example
  study files' instances of them); ``POST /api/run`` takes one as ``task``.
- ``GET /api/files?path=``, ``GET /api/file?path=``, ``POST /api/file`` (save, save as),
  ``GET /api/default``: the embedded default experiment.
- ``POST /api/validate``, ``POST /api/set`` (slider edits), ``POST /api/resolved``: bounded
  (text size, time) in the checker worker.
- ``POST /api/derive``, ``POST /api/grow``: computed in the interactive worker. Every POST may
  name its ``client`` (a browser tab); a newer request of the same client and kind supersedes an
  older one; ``POST /api/cancel`` cancels a client's channel. A cancelled job answers 409 with
  ``{"cancelled": true, "reason": ...}``.
- ``POST /api/run`` starts a run job in the client's run worker; ``GET /api/jobs/{id}/events``
  streams its progress (server-sent events, the end with its ``reason`` if cancelled);
  ``GET /api/jobs/{id}/result``; ``POST /api/jobs/{id}/cancel``.
- ``POST /api/runfile`` runs a study or evolution file (``lmorph study`` / ``lmorph evolve``)
  into a new folder, a job as a run's.
- ``GET /api/open?path=``: a run directory, study or evolution folder; ``POST /api/replay``
  starts the job that recomputes a run's mass positions; ``POST /api/study/experiment``.

Security (docs/studio.md): every request but ``/static/`` needs the token (query, cookie or
``Authorization`` header; :class:`Guard`); requests whose Host header is not one of the server's
own names are refused (DNS rebinding); a GET from another site (``Sec-Fetch-Site``) is refused;
a POST must be JSON and, when it has an Origin, come from the page's own origin; file access is
confined to the root and writes to ``.toml`` files and new run folders, never dot-paths
(:mod:`.files`); the workers run under the memory limit (:func:`.worker.limit_memory`); no
endpoint evaluates code (grammars are parsed by lmorph's own expression compiler).
User errors answer 400 with ``{"errors": [{message, key, line}]}``; bugs answer 500 with a
one-line message and print the traceback on the server's terminal only.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import json
import re
import secrets
import socket
import sys
import time
import traceback
from collections.abc import AsyncIterator
from http.cookies import SimpleCookie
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


def cookie_name(port: int | None) -> str:
    """The token's cookie: one per port (browsers share cookies between the ports of a host)."""
    return f"lmorph-studio-token-{port}"


def _refusal(status: int, message: str) -> tuple[int, bytes, bytes]:
    body = json.dumps({"errors": [{"message": message, "line": None}]}).encode()
    return status, body, b"application/json"


NO_TOKEN_PAGE = (
    "<!doctype html><meta charset=utf-8><title>lmorph studio</title>"
    "<p>lmorph studio: this page needs the studio's token. Open the address that "
    "<code>lmorph studio</code> printed on its first line (it ends in <code>?token=...</code>)."
)


class Guard:
    """ASGI middleware: the token, the Host header, origin, fetch-site and content-type checks,
    security headers.

    ``token`` None: no token is required (``--no-token``). Otherwise every request except
    ``/static/...`` must carry it: ``?token=`` in the query (the first load; the answer then
    sets an HttpOnly, SameSite=Strict cookie), the cookie, or an ``Authorization: token T``
    header; compared with :func:`hmac.compare_digest`; else 403.
    """

    def __init__(
        self, app: Any, names: set[str], port_ref: dict[str, int], token: str | None = None
    ) -> None:
        self.app = app
        self.names = names
        self.port_ref = port_ref
        self.token = token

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

    def given_token(self, scope: dict, headers: dict[str, str]) -> tuple[str | None, bool]:
        """The token a request carries, and whether it came in the query string."""
        query = scope.get("query_string", b"").decode("latin-1")
        m = re.search(r"(?:^|&)token=([^&]*)", query)
        if m:
            from urllib.parse import unquote

            return unquote(m.group(1)), True
        auth = headers.get("authorization", "")
        scheme, _, value = auth.partition(" ")
        if scheme.lower() in ("token", "bearer") and value.strip():
            return value.strip(), False
        cookies: SimpleCookie = SimpleCookie()
        with contextlib.suppress(Exception):
            cookies.load(headers.get("cookie", ""))
        morsel = cookies.get(cookie_name(self.port_ref.get("port")))
        return (morsel.value if morsel is not None else None), False

    def check(self, scope: dict, headers: dict[str, str]) -> tuple[tuple | None, bool]:
        """A refusal ``(status, body, content type)`` or None; and whether to set the cookie."""
        host = headers.get("host", "")
        if not self.allowed_host(host):
            return _refusal(
                403, f"refused: Host {host!r} is not this server (DNS rebinding guard)"
            ), False
        path = scope.get("path", "")
        method = scope.get("method", "GET")
        site = headers.get("sec-fetch-site")
        navigate = headers.get("sec-fetch-mode") == "navigate" and path == "/"
        if (
            scope["type"] == "http"
            and method in ("GET", "HEAD")
            and site not in (None, "same-origin", "none")
            and not navigate
        ):
            return _refusal(403, f"refused: a {site} request (Sec-Fetch-Site)"), False
        set_cookie = False
        if self.token is not None and not path.startswith("/static/"):
            given, in_query = self.given_token(scope, headers)
            if given is None or not hmac.compare_digest(
                given.encode("utf-8", "replace"), self.token.encode()
            ):
                what = "a wrong token" if given is not None else "no token"
                if path == "/":
                    return (403, NO_TOKEN_PAGE.encode(), b"text/html; charset=utf-8"), False
                return _refusal(
                    403,
                    f"refused: {what} (open the address lmorph studio printed, with ?token=)",
                ), False
            set_cookie = in_query
        if scope["type"] == "http" and method not in ("GET", "HEAD"):
            origin = headers.get("origin")
            ctype = headers.get("content-type", "").split(";")[0].strip().lower()
            if origin is not None and not self.allowed_origin(origin):
                return _refusal(403, f"refused: cross-origin request from {origin!r}"), False
            if ctype != "application/json":
                return _refusal(415, "refused: requests must be JSON (application/json)"), False
        return None, set_cookie

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        problem, set_cookie = self.check(scope, headers)
        if problem is not None:
            status, body, ctype = problem
            await send(
                {
                    "type": "http.response.start",
                    "status": status,
                    "headers": [
                        (b"content-type", ctype),
                        (b"content-length", str(len(body)).encode()),
                        (b"cache-control", b"no-store"),
                    ],
                }
            )
            await send({"type": "http.response.body", "body": body})
            return

        extra = [
            (b"content-security-policy", CSP.encode()),
            (b"x-content-type-options", b"nosniff"),
            (b"x-frame-options", b"DENY"),
            (b"referrer-policy", b"no-referrer"),
            (b"cache-control", b"no-store"),
        ]
        if set_cookie and self.token is not None:
            cookie = (
                f"{cookie_name(self.port_ref.get('port'))}={self.token}; Path=/; HttpOnly; "
                "SameSite=Strict"
            )
            extra.append((b"set-cookie", cookie.encode("latin-1")))

        async def send_with_headers(message: dict) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []), *extra]}
            await send(message)

        await self.app(scope, receive, send_with_headers)


def _errors(status: int, errors: list[dict[str, Any]]) -> JSONResponse:
    return JSONResponse({"errors": errors}, status_code=status)


def _user_error(exc: LmorphError, text: str | None = None, source: str | None = None) -> Response:
    status = exc.status if isinstance(exc, PathError) else 400
    return _errors(status, core.error_list(str(exc), text, source))


#: Text the page may send for validation as you type (files are TOML of a few KiB).
MAX_VALIDATE_BYTES = 512 * 1024
#: Seconds a validation (or a slider edit, a resolved TOML) may take before it is stopped.
VALIDATE_TIMEOUT_S = 10.0
#: Run workers at most (one per browser tab that runs; an idle one is handed on).
MAX_RUNNERS = 4
_CLIENT = re.compile(r"[A-Za-z0-9_-]{1,64}")
TOKEN_RE = re.compile(r"[A-Za-z0-9._~-]{8,256}")


class Studio:
    """The application state: the root, the workers, the jobs, the run folders it made."""

    def __init__(self, root: Root, initial: str | None = None) -> None:
        self.root = root
        self.initial = initial
        self.checker = Worker("check")
        self.interactive = Worker("interactive")
        self.runners: dict[str, Worker] = {}
        #: a run worker started with the server, handed to the first tab that runs
        self.spare: Worker | None = Worker("run-1")
        self.jobs: dict[str, Job] = {}
        #: run folders this studio created (the only existing folders a run may write into)
        self.made: set[Path] = set()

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
    def client(data: dict[str, Any]) -> str:
        """The browser tab a request comes from (its own job channels); '' when none."""
        c = data.get("client")
        if c is None or c == "":
            return ""
        if not isinstance(c, str) or not _CLIENT.fullmatch(c):
            raise PathError("client: must be 1 to 64 letters, digits, '-' or '_'", 400)
        return c

    @staticmethod
    def doc(data: dict[str, Any], limit: int = MAX_TEXT_BYTES) -> tuple[str, str, int | None]:
        text, seed = data.get("text"), data.get("seed")
        source = data.get("source") or "untitled.toml"
        if not isinstance(text, str):
            raise PathError("text: must be a string", 400)
        if len(text) > limit:
            raise PathError(
                f"text: {len(text):,} characters, more than the {limit // 1024:,} KiB the "
                "studio checks (files are TOML of a few KiB)",
                413,
            )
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

    def runner(self, client: str) -> Worker:
        """The run worker of a browser tab (started on first use)."""
        w = self.runners.get(client)
        if w is not None:
            return w
        if self.spare is not None:
            w, self.spare = self.spare, None
        elif len(self.runners) >= MAX_RUNNERS:
            idle = next((k for k, v in self.runners.items() if not v.busy()), None)
            if idle is None:
                raise PathError(
                    f"{MAX_RUNNERS} tabs are running already: wait for one, or cancel it", 429
                )
            w = self.runners.pop(idle)
        else:
            w = Worker(f"run-{len(self.runners) + 2}")
            w.start()
        self.runners[client] = w
        return w

    async def compute(
        self, worker: Worker, job: Job, *, timeout: float | None = None, older: float = 0.0
    ) -> bytes | Response:
        """Run an interactive job: its JSON result, or the answer that says why not.

        A newer job of the same channel supersedes this one (queued: at once; running: after
        ``older`` seconds). ``timeout``: the job is stopped after so many seconds.
        """
        what = job.channel.rpartition("/")[2] or job.op
        worker.cancel_channel(job.channel, older, f"superseded by a newer {what} of this tab")
        timer = None
        if timeout is not None:
            reason = f"{what} took longer than {timeout:g} s and was stopped"
            timer = asyncio.get_running_loop().call_later(timeout, worker.cancel, job, reason)
        try:
            return await worker.run(job)
        except Cancelled as exc:
            return JSONResponse({"cancelled": True, "reason": exc.reason}, status_code=409)
        except UserError as exc:
            return _errors(400, exc.errors)
        except InternalError as exc:
            return _errors(500, [{"message": f"internal error: {exc}", "line": None}])
        finally:
            if timer is not None:
                timer.cancel()

    async def check(self, op: str, kwargs: dict[str, Any], client: str) -> bytes | Response:
        """A bounded text job (validation, slider edit, resolved TOML) in the checker."""
        label = {"validate": "validation", "set": "slider edit", "resolved": "resolved TOML"}[op]
        job = Job(op, kwargs, channel=f"{client}/{label}")
        return await self.compute(
            self.checker, job, timeout=VALIDATE_TIMEOUT_S, older=SUPERSEDE_AFTER_S
        )

    @staticmethod
    def answer(result: bytes | Response) -> Response:
        if isinstance(result, Response):
            return result
        return Response(result, media_type="application/json")

    # ---------------------------------------------------------------- routes
    async def index(self, request: Request) -> Response:
        return FileResponse(STATIC / "index.html", media_type="text/html")

    async def info(self, request: Request) -> Response:
        from lmorph import __version__

        examples = [{"path": rel, "kind": kind} for _, rel, kind in self.examples()]
        return JSONResponse(
            {
                "version": __version__,
                "root": str(self.root.path),
                "initial": self.initial,
                "examples": examples,
            }
        )

    def examples(self) -> list[tuple[Path, str, str | None]]:
        """The root's ``examples/**/*.toml`` (at most 200, no dot-paths, none outside the
        root): ``(path, name, kind)``."""
        out: list[tuple[Path, str, str | None]] = []
        ex = self.root.path / "examples"
        if ex.is_dir() and self.root.inside(ex):
            for p in sorted(ex.rglob("*.toml")):
                if not self.root.inside(p):
                    continue
                rel = self.root.rel(p)
                if not any(s.startswith(".") for s in rel.split("/")):
                    out.append((p, rel, core.file_kind(p)))
        return out[:200]

    async def tasks(self, request: Request) -> Response:
        """The Run view's task choices: the registry's single-run tasks and the single-run
        instances of the example study files (:func:`core.task_choices`)."""

        def choices() -> list[dict[str, Any]]:
            studies = [(p, rel) for p, rel, kind in self.examples() if kind == "study"]
            return core.task_choices(studies)

        return JSONResponse({"tasks": await run_in_threadpool(choices)})

    async def files(self, request: Request) -> Response:
        rel = request.query_params.get("path", "")
        return JSONResponse(await run_in_threadpool(self.root.listdir, rel, core.folder_kind))

    async def file_get(self, request: Request) -> Response:
        rel = request.query_params.get("path", "")
        text = await run_in_threadpool(self.root.read_text, rel)
        path = self.root.resolve(rel)
        return JSONResponse(
            {"path": self.root.rel(path), "text": text, "kind": core.file_kind(path)}
        )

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
        data = await self.body(request)
        text, source, _ = self.doc(data, MAX_VALIDATE_BYTES)
        base = None
        with contextlib.suppress(LmorphError):
            base = str(self.root.resolve(source).parent)
        kwargs = {"text": text, "source": source, "base": base}
        return self.answer(await self.check("validate", kwargs, self.client(data)))

    async def set_value(self, request: Request) -> Response:
        data = await self.body(request)
        text, _, _ = self.doc(data, MAX_VALIDATE_BYTES)
        key, value = data.get("key"), data.get("value")
        if not isinstance(key, str):
            raise PathError("key: must be a string", 400)
        kwargs = {"text": text, "key": key, "value": value}
        return self.answer(await self.check("set", kwargs, self.client(data)))

    async def resolved(self, request: Request) -> Response:
        data = await self.body(request)
        text, source, seed = self.doc(data, MAX_VALIDATE_BYTES)
        kwargs = {"text": text, "source": source, "seed": seed}
        return self.answer(await self.check("resolved", kwargs, self.client(data)))

    async def derive(self, request: Request) -> Response:
        data = await self.body(request)
        text, source, seed = self.doc(data)
        channel = f"{self.client(data)}/derivation"
        job = Job("derive", {"text": text, "source": source, "seed": seed}, channel=channel)
        return self.answer(await self.compute(self.interactive, job, older=SUPERSEDE_AFTER_S))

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
        job = Job("grow", kwargs, channel=f"{self.client(data)}/growth")
        return self.answer(await self.compute(self.interactive, job, older=SUPERSEDE_AFTER_S))

    async def cancel(self, request: Request) -> Response:
        data = await self.body(request)
        client = self.client(data)
        channel = {"derive": "derivation", "grow": "growth"}.get(str(data.get("channel")))
        if data.get("channel") == "run":
            w = self.runners.get(client)
            if w is not None:
                for job in [*w.queue, w.job]:
                    if job is not None:
                        w.cancel(job, "cancelled by the user")
        elif channel is not None:
            self.interactive.cancel_channel(f"{client}/{channel}", 0.0)
        else:
            raise PathError("channel: one of derive, grow, run", 400)
        return JSONResponse({"ok": True})

    async def run(self, request: Request) -> Response:
        data = await self.body(request)
        text, source, seed = self.doc(data)
        client = self.client(data)
        out = data.get("out")
        if out not in (None, "") and not isinstance(out, str):
            raise PathError("out: must be a folder path or null", 400)
        out_path = None
        if out not in (None, ""):
            out_path = await run_in_threadpool(self.run_dir, out)
        task = data.get("task")
        if task is not None and not isinstance(task, dict):
            raise PathError("task: must be {kind, name, config} or null", 400)
        checked = await self.check(
            "resolved", {"text": text, "source": source, "seed": seed, "task": task}, client
        )
        if isinstance(checked, Response):  # refuse a bad file at once, with its lines
            return checked
        runner = self.runner(client)
        if out_path is not None:
            self.made.add(out_path)
        kwargs = {
            "text": text,
            "source": source,
            "seed": seed,
            "out": None if out_path is None else str(out_path),
            "out_label": None if out_path is None else self.root.rel(out_path),
            "gif": bool(data.get("gif")),
            "task": task,
        }
        job = Job("run", kwargs, channel=f"{client}/run")
        return self.start(runner, job, supersede="superseded by a newer run of this tab")

    async def run_file(self, request: Request) -> Response:
        """``POST /api/runfile`` {text, source, out}: ``lmorph study`` or ``lmorph evolve`` of
        a study or evolution file into a new folder ``out`` (or one this studio made, where it
        resumes), in the tab's run worker; a job as a run's."""
        data = await self.body(request)
        text, source, _ = self.doc(data)
        client = self.client(data)
        out = data.get("out")
        if not isinstance(out, str) or not out.strip():
            raise PathError("out: the folder to write is needed", 400)
        out_path = await run_in_threadpool(self.run_dir, out.strip())
        base = None
        with contextlib.suppress(LmorphError):
            base = str(self.root.resolve(source).parent)
        self.made.add(out_path)
        kwargs = {
            "text": text,
            "source": source,
            "out": str(out_path),
            "out_label": self.root.rel(out_path),
            "base": base,
        }
        job = Job("run_file", kwargs, channel=f"{client}/run")
        runner = self.runner(client)
        return self.start(runner, job, supersede="superseded by a newer run of this tab")

    def run_dir(self, rel: str) -> Path:
        """A run folder to write: a new one, or one this studio made (never a dot-path)."""
        p = self.root.output_dir(rel)
        if p.exists() and p not in self.made:
            raise PathError(
                f"{rel}: exists already (a run writes a new folder; choose another name)", 409
            )
        return p

    def start(self, worker: Worker, job: Job, *, supersede: str | None) -> Response:
        if supersede is not None:
            for other in [*worker.queue, worker.job]:
                if other is not None and other.channel == job.channel:
                    worker.cancel(other, supersede)
        self.keep(job)

        async def go() -> None:
            with contextlib.suppress(Cancelled, UserError, InternalError):
                await worker.run(job)
            job.emit(
                {"type": "end", "state": job.state, "errors": job.errors, "reason": job.reason}
            )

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
        return JSONResponse({"state": job.state, "reason": job.reason}, status_code=409)

    async def job_cancel(self, request: Request) -> Response:
        job = self.job(request)
        for worker in (*self.runners.values(), self.interactive):
            if job in worker.queue or worker.job is job:
                worker.cancel(job, "cancelled by the user")
        if job.state == "queued" and not job.cancelled:  # not yet handed to its worker: it
            job.cancelled, job.reason = True, "cancelled by the user"  # stops when it gets there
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
        client = self.client(data)
        job = Job("replay", {"path": path, "rel": self.root.rel(path)}, channel=f"{client}/replay")
        return self.start(self.runner(client), job, supersede=None)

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
    root: str | Path,
    *,
    initial: str | None = None,
    host: str = "127.0.0.1",
    port: int = 8765,
    token: str | None = None,
) -> tuple[Starlette, dict[str, int]]:
    """The ASGI application (wrapped in its :class:`Guard`, which requires ``token`` unless it
    is None) and the port cell the guard checks (set it when the port is known)."""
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
        Route("/api/tasks", wrap(s.tasks)),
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
        Route("/api/runfile", wrap(s.run_file), methods=["POST"]),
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
        studio.checker.start()
        studio.interactive.start()
        if studio.spare is not None:
            studio.spare.start()
        try:
            yield
        finally:
            spare = [] if studio.spare is None else [studio.spare]
            for w in (studio.checker, studio.interactive, *studio.runners.values(), *spare):
                w.stop()

    app = Starlette(routes=routes, lifespan=lifespan)
    app.state.studio = studio
    port_ref = {"port": port}
    return Guard(app, own_names(host), port_ref, token), port_ref  # type: ignore[return-value]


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
    token: str | None = None,
    no_token: bool = False,
) -> int:
    """``lmorph studio``: check the arguments, bind, print the URL, open the browser, serve.

    ``token``: the one every request must carry (default: a new random one per start);
    ``no_token``: none (a warning says what that allows).
    """
    import uvicorn

    from lmorph.errors import ConfigError

    if no_token and token is not None:
        raise ConfigError("--token and --no-token: give one of them")
    if token is not None and not TOKEN_RE.fullmatch(token):
        raise ConfigError(
            "--token: 8 to 256 letters, digits, '-', '_', '.' or '~' (it goes in URLs and cookies)"
        )
    if not no_token and token is None:
        token = secrets.token_urlsafe(32)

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
    app, port_ref = create_app(
        r.path, initial=initial, host=host, port=actual, token=None if no_token else token
    )
    port_ref["port"] = actual
    url = url_for(host, actual) + ("" if no_token else f"?token={token}")
    print(f"lmorph studio: {url}", flush=True)
    if no_token:
        print(
            "lmorph studio: warning: --no-token: any program or user of this machine that can "
            f"reach the port can read the files under {r.path} and write its .toml files",
            file=sys.stderr,
            flush=True,
        )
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
        local = (
            url
            if is_loopback(host)
            else url_for("127.0.0.1", actual) + url[len(url_for(host, actual)) :]
        )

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
