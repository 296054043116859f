"""``lmorph studio [FILE] [--host 127.0.0.1] [--port 8765] [--root DIR] [--no-browser]
[--token TOKEN | --no-token]``.

Starts the local web application (docs/studio.md) and prints
``lmorph studio: http://HOST:PORT/?token=TOKEN`` as its first line. The server stack is the
optional extra ``studio``; it is imported only when the command runs, so ``lmorph --help``
never loads it.
"""

from __future__ import annotations

import argparse
import importlib.util
from typing import Any

#: The modules of the ``studio`` extra.
NEEDS: tuple[str, ...] = ("starlette", "uvicorn", "tomlkit")


def register(subparsers: Any) -> None:
    """Add the ``studio`` sub-command."""
    p = subparsers.add_parser(
        "studio",
        help="the simulation environment: edit, derive, grow and run in the browser",
        description="Start the local web application: edit grammars, growth instructions and "
        "experiments with validation as you type, step derivations, watch networks grow "
        "instruction by instruction, run experiments and replay them, open run, study and "
        "evolution folders (docs/studio.md). Files are read and written under --root only.",
        epilog="Example: lmorph studio examples/paper/experiment.toml",
    )
    p.add_argument(
        "file",
        nargs="?",
        metavar="FILE",
        default=None,
        help="a TOML file or result folder to open (under the root)",
    )
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1; any other address warns: files under "
        "the root become reachable from other machines)",
    )
    p.add_argument(
        "--port", type=int, default=8765, help="port to listen on (default 8765; 0: a free one)"
    )
    p.add_argument(
        "--root",
        metavar="DIR",
        default=".",
        help="the folder the studio may read and write (default: the current directory)",
    )
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    tok = p.add_mutually_exclusive_group()
    tok.add_argument(
        "--token",
        default=None,
        help="the token every request must carry (default: a new random one each start, "
        "printed in the URL of the first line)",
    )
    tok.add_argument(
        "--no-token",
        action="store_true",
        help="require no token (warns: any local program or user could then read and write)",
    )
    p.set_defaults(func=run)


def missing_modules() -> list[str]:
    """The modules of the ``studio`` extra that are not installed."""
    return [m for m in NEEDS if importlib.util.find_spec(m) is None]


def run(args: argparse.Namespace) -> int:
    """Check the extra, then serve until Ctrl-C."""
    from lmorph.errors import ConfigError

    missing = missing_modules()
    if missing:
        raise ConfigError(
            f"lmorph studio needs the optional extra 'studio' ({', '.join(missing)} not "
            "installed): pip install 'lmorph[studio]' (in this repository: "
            ".venv/bin/pip install -e '.[studio]', or make test, which installs it)"
        )
    from lmorph.studio.server import serve

    return serve(
        args.file,
        host=args.host,
        port=args.port,
        root=args.root,
        browser=not args.no_browser,
        token=args.token,
        no_token=args.no_token,
    )
