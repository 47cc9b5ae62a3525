"""The playground's web app (FastAPI): the page and its files, the control schema, one WebSocket
per tab that streams frames and status and takes the page's commands, and the downloads.

Protocol on ``/ws``: the server sends binary frames (:meth:`Session.frame`) and JSON messages
(``hello``, ``status``, ``values``, ``error``, ``ok``); the page sends JSON commands
``{"op": ...}`` (see :func:`_command`). Stepping and rendering run on one worker thread shared by
all tabs, so the compiled kernel is never entered by two threads at once.
"""

from __future__ import annotations

import asyncio
import json
import logging
import secrets
from concurrent.futures import ThreadPoolExecutor
from contextlib import asynccontextmanager
from importlib import resources

from fastapi import FastAPI, HTTPException, WebSocket, WebSocketDisconnect
from fastapi.responses import HTMLResponse, Response
from fastapi.staticfiles import StaticFiles

from chuteflow.config import Config
from chuteflow.errors import ChuteflowError
from chuteflow.playground.controls import control_schema
from chuteflow.playground.session import Limits, Session, error_message

log = logging.getLogger("chuteflow.playground")

#: frames per second the stream aims at while running (the view needs >= 20)
TARGET_FPS = 30


def create_app(config: Config, *, limits: Limits = Limits(), max_sessions: int = 8) -> FastAPI:
    """The app for one server: every tab starts from ``config`` (the operator's, so its file
    paths, if any, are trusted) and gets its own :class:`Session`."""
    worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="chuteflow-step")

    @asynccontextmanager
    async def lifespan(_app):
        yield
        worker.shutdown(wait=False, cancel_futures=True)

    app = FastAPI(title="chuteflow playground", docs_url=None, redoc_url=None, openapi_url=None, lifespan=lifespan)
    static = resources.files("chuteflow.playground") / "static"
    app.mount("/static", StaticFiles(directory=str(static)), name="static")
    sessions: dict[str, Session] = {}
    app.state.sessions, app.state.worker = sessions, worker

    async def on_worker(fn, *args):
        return await asyncio.get_running_loop().run_in_executor(worker, fn, *args)

    @app.get("/", response_class=HTMLResponse)
    def index():
        return (static / "index.html").read_text(encoding="utf-8")

    @app.get("/api/controls")
    def controls():
        from chuteflow.scenarios import scenarios

        return {"controls": control_schema(), "presets": sorted(scenarios()),
                "max_grid": limits.max_grid, "max_upload": limits.max_upload}

    def _session(sid: str) -> Session:
        if sid not in sessions:
            raise HTTPException(404, "no such session (it ends when its tab closes)")
        return sessions[sid]

    async def _download(sid: str, make: str, ext: str, media_type: str) -> Response:
        """The session's ``make()`` (built on the worker thread) as an attachment named after
        the run and its step."""
        s = _session(sid)
        body = await on_worker(getattr(s, make))
        name = f"chuteflow-{s.model.config.name}-step{s.model.state.step}.{ext}"
        return Response(body, media_type=media_type,
                        headers={"Content-Disposition": f'attachment; filename="{name}"'})

    @app.get("/api/{sid}/config.toml")
    async def download_config(sid: str):
        return await _download(sid, "download_toml", "toml", "application/toml")

    @app.get("/api/{sid}/snapshot.nc")
    async def download_snapshot(sid: str):
        return await _download(sid, "snapshot_netcdf", "nc", "application/x-netcdf")

    @app.websocket("/ws")
    async def ws(socket: WebSocket):
        await socket.accept()
        if len(sessions) >= max_sessions:
            await socket.send_text(json.dumps({"type": "error", "message":
                                               f"chuteflow: error: this server runs at most {max_sessions} tabs at once"}))
            await socket.close()
            return
        session = await on_worker(lambda: Session(config, limits=limits, trusted=True))
        sid = secrets.token_urlsafe(12)
        sessions[sid] = session
        await socket.send_text(json.dumps({"type": "hello", "session": sid}))
        await socket.send_text(json.dumps(session.values()))
        streamer = asyncio.create_task(_stream(socket, session, on_worker))
        try:
            while True:
                msg = await socket.receive_text()
                reply = await on_worker(_command, session, msg)
                for r in reply:
                    await socket.send_text(json.dumps(r))
        except WebSocketDisconnect:
            pass
        finally:
            streamer.cancel()
            sessions.pop(sid, None)

    return app


async def _stream(socket: WebSocket, session: Session, on_worker) -> None:
    """Step and send frames: at TARGET_FPS while running, on change while paused."""
    loop = asyncio.get_running_loop()
    period = 1.0 / TARGET_FPS
    try:
        while True:
            t0 = loop.time()
            if session.running or session.dirty:
                # one hand-off to the worker per frame: on a busy machine each wake-up of a thread costs
                out = await on_worker(_tick, session)
                if out is not None:
                    await socket.send_bytes(out[0])
                    await socket.send_text(out[1])
            await asyncio.sleep(max(0.0, period - (loop.time() - t0)))
    except asyncio.CancelledError:
        return
    except Exception as exc:  # noqa: BLE001 - the tab went away mid-send (the kind depends on the server)
        log.debug("stream of a tab ended: %r", exc)


def _tick(session: Session):
    """One frame's work on the worker: step if running, then the frame and its status if changed."""
    if session.running:
        session.advance()
    if not session.dirty:
        return None
    return session.frame(), json.dumps(session.status())


def _command(session: Session, text: str) -> list[dict]:
    """Apply one command from the page; an error leaves the run as it was (and running)."""
    try:
        msg = json.loads(text)
        if not isinstance(msg, dict):
            raise ValueError("a command is a JSON object")
    except ValueError as exc:
        return [{"type": "error", "message": f"chuteflow: error: bad command: {exc}"}]
    op = msg.get("op")
    try:
        if op == "run":
            session.running = True
        elif op == "pause":
            session.running = False
        elif op == "step":
            session.advance(max(1, min(int(msg.get("n", 1)), 100000)))
        elif op == "reset":
            if msg.get("seed") is not None:
                session.set("run.seed", str(msg["seed"]))
            else:
                session.reset()
        elif op == "set":
            session.set(str(msg["key"]), msg["value"])
        elif op == "inflow":
            session.toggle_inflow()
        elif op == "paint":
            session.paint(str(msg.get("mode")), msg.get("cells", []))
            return []
        elif op == "preset":
            from chuteflow.config import load_scenario

            session.reset(load_scenario(str(msg["name"])))
        elif op == "upload":
            session.load_toml(str(msg.get("text", "")))
        elif op == "speed":
            session.steps_per_frame = max(1, min(int(msg["steps_per_frame"]), 10000))
            return []
        elif op == "view":
            if msg.get("mode") not in ("relief", "depth"):
                raise ChuteflowError(f"view '{msg.get('mode')}' is not allowed: expected relief or depth")
            session.view = msg["mode"]
            session.dirty = True
            return []
        else:
            raise ChuteflowError(f"unknown command '{op}'")
    except (ChuteflowError, KeyError, TypeError, ValueError) as exc:
        if not isinstance(exc, ChuteflowError):
            exc = ChuteflowError(f"bad '{op}' command: {exc.__class__.__name__} {exc}")
        return [{"type": "error", "message": error_message(exc)}, session.values()]
    except Exception as exc:  # noqa: BLE001 - the run and the connection go on; the page is told
        log.exception("playground command %r failed", op)
        return [{"type": "error", "message": error_message(exc)}, session.values()]
    session.dirty = True
    return [{"type": "ok", "op": op}, session.values()]
