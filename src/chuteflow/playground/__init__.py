"""The live playground (``chuteflow serve``): a local web app that runs a configuration, shows it
frame by frame, takes parameter changes and obstacle edits while it runs, and downloads a
configuration whose ``[[events]]`` replay the session bit for bit. See docs/playground.md."""

from chuteflow.playground.session import Limits, Session

__all__ = ["Session", "Limits", "create_app", "serve"]


def create_app(*args, **kwargs):
    from chuteflow.playground.app import create_app as _create

    return _create(*args, **kwargs)


def serve(config, *, host: str = "127.0.0.1", port: int = 8000, limits: Limits = Limits(),
          max_sessions: int = 8, announce=print) -> None:
    """Serve the playground for ``config`` until interrupted; ``announce`` gets the address."""
    import socket

    import uvicorn

    from chuteflow.errors import ChuteflowError

    Session(config, limits=limits)  # refuse a configuration the server could not run, before binding
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        raise ChuteflowError(f"cannot listen on {host}:{port}: {exc.strerror}") from None
    bound = sock.getsockname()[1]
    app = create_app(config, limits=limits, max_sessions=max_sessions)
    cfg = uvicorn.Config(app, log_level="warning", ws_max_size=limits.max_upload * 2 + 65536)
    shown = f"[{host}]" if ":" in host else host
    announce(f"chuteflow playground: http://{shown}:{bound}/  ('{config.name}', {config.grid.ny}x{config.grid.nx}; Ctrl-C to stop)")
    uvicorn.Server(cfg).run(sockets=[sock])
