"""``benchbin rig serve|status|stop|token``: the rig server and a few calls to one."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from ..errors import InputError


def _params(args) -> dict:
    from ..protocol.load import params_from_overrides

    params = params_from_overrides(args.param)
    if args.protocol is not None:
        params["protocol"] = args.protocol
    if args.set:
        params["set"] = list(args.set)
    if args.folder is not None:
        params["folder"] = args.folder
    return params


def _state_dir(args) -> Path:
    from ..cache import cache_root

    folder = Path(args.state_dir) if args.state_dir else cache_root() / "rig" / args.driver
    state = folder / "state.jsonl"
    if args.fresh and state.exists():
        kept = state.with_name(f"state-{time.strftime('%Y%m%d-%H%M%S')}.jsonl")
        state.rename(kept)
        print(f"benchbin rig: previous journal kept as {kept}", file=sys.stderr)
    return folder


def cmd_serve(args) -> int:
    from ..rig.auth import check_bind, server_token
    from ..rig.console import Console
    from ..rig.drivers import make_driver
    from ..rig.server import open_server
    from ..rig.workspace import parse_box

    token = server_token(args.token_file)  # before anything else: no token, no server
    if (args.cert is None) != (args.key is None):
        raise InputError("--cert and --key go together (TLS needs both)")
    check_bind(args.host, args.cert is not None, args.allow_insecure_remote)  # before a driver touches hardware
    box = parse_box(args.workspace) if args.workspace else None
    driver = make_driver(args.driver, _params(args), Console(sys.stdin, sys.stderr))
    try:
        server = open_server(driver, token, _state_dir(args), box, host=args.host, port=args.port,
                             cert=args.cert, key=args.key, allow_insecure_remote=args.allow_insecure_remote,
                             max_request_bytes=args.max_request_bytes)
    except BaseException:
        driver.close()
        raise
    print(f"benchbin rig: driver {args.driver} serving on {server.url} (state in {server.service.state.folder}, "
          f"workspace box {server.service.workspace.describe()})",
          file=sys.stderr, flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print("benchbin rig: stopped", file=sys.stderr)
    finally:
        server.close()
    return 0


def _call(args, method: str, path: str) -> dict:
    from ..backends.rig.backend import client_token
    from ..backends.rig.client import RigClient, check
    from ..backends.rig.config import RigConfig
    from ..errors import first_validation_problem

    try:
        config = RigConfig(url=args.url, token_env=args.token_env, token_file=args.token_file, ca_file=args.ca_file)
    except ValueError as exc:
        raise InputError(f"--url: {first_validation_problem(exc)}") from None
    client = RigClient(config.url, client_token(config), ca_file=config.ca_file, retries=1)
    try:
        ans = client.call(method, path, {} if method == "POST" else None, what=path)
    finally:
        client.close()
    return check(ans, config.url, path, args.token_file or f"${args.token_env}")


def cmd_status(args) -> int:
    st = _call(args, "GET", "/v1/status")
    if args.json:
        print(json.dumps(st, indent=2))
        return 0
    d, t = st["driver"], st.get("trial")
    print(f"rig at {args.url}: wire protocol {st['protocol']}, benchbin {st['benchbin']}, driver {d.get('name')} "
          f"({d.get('description', '')}){', STOPPED' if st.get('stopped') else ''}")
    if t is None:
        print("  no trial under way")
    else:
        print(f"  trial {t['key']} ({t['uid']}): {t['n_objects']} objects, {len(t['executed'])} executes"
              + (f", running {t['running']}" if t.get("running") else ""))
    return 0


def cmd_stop(args) -> int:
    _call(args, "POST", "/v1/stop")
    print(f"rig at {args.url}: stopped")
    return 0


def cmd_token(args) -> int:
    from ..rig.auth import new_token

    print(new_token())
    return 0


def add_parser(sub, parser_class) -> None:
    from ..rig.auth import TOKEN_ENV
    from ..rig.wire import MAX_REQUEST_BYTES
    from .grasps import positive_int

    r = sub.add_parser("rig", help="serve a robot cell (or a simulator) to `backend: rig` runs",
                       description="The physical-rig adapter: `rig serve` puts a driver behind the authenticated "
                                   "wire protocol (/v1/); `status` and `stop` talk to a running server.")
    rs = r.add_subparsers(dest="rig_cmd", required=True, parser_class=parser_class)
    s = rs.add_parser("serve", help="serve a driver over HTTP(S)",
                      description=f"Serve a rig driver. The bearer token comes from ${TOKEN_ENV} or --token-file "
                                  "(at least 16 characters; `benchbin rig token` makes one).")
    s.add_argument("--driver", required=True, help="sim, replay, or a registered driver (benchbin.rig_drivers)")
    s.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1; others need TLS)")
    s.add_argument("--port", type=int, default=8765, help="port (default 8765; 0 = any free one)")
    s.add_argument("--token-file", help=f"file holding the token (mode 600), instead of ${TOKEN_ENV}")
    s.add_argument("--protocol", help="sim: the protocol whose heaps, seeds and execution model it serves")
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help="sim: --set overrides of that protocol")
    s.add_argument("--folder", help="replay: the folder of recorded depth images")
    s.add_argument("--param", action="append", metavar="KEY=VALUE", help="another driver setting (repeatable)")
    s.add_argument("--workspace", metavar="X0,Y0,Z0,X1,Y1,Z1",
                   help="robot-frame box (m) every grasp waypoint must lie in (default: the driver's; sim: the "
                        "protocol's)")
    s.add_argument("--state-dir", help="the server's journal (default: the benchbin cache's rig/<driver>)")
    s.add_argument("--fresh", action="store_true", help="set the previous journal aside and start with no trial")
    s.add_argument("--cert", help="TLS certificate (PEM)")
    s.add_argument("--key", help="TLS private key (PEM)")
    s.add_argument("--allow-insecure-remote", action="store_true",
                   help="allow a non-loopback --host without TLS (trusted networks only)")
    s.add_argument("--max-request-bytes", type=positive_int, default=MAX_REQUEST_BYTES,
                   help=f"largest request body accepted (default {MAX_REQUEST_BYTES})")
    s.set_defaults(func=cmd_serve)
    for name, fn, text in (("status", cmd_status, "the rig's driver and current trial"),
                           ("stop", cmd_stop, "halt the rig's motion now")):
        p = rs.add_parser(name, help=text, description=text[0].upper() + text[1:] + ".")
        p.add_argument("--url", default="http://127.0.0.1:8765", help="the rig server (default http://127.0.0.1:8765)")
        p.add_argument("--token-env", default=TOKEN_ENV, help=f"variable holding the token (default {TOKEN_ENV})")
        p.add_argument("--token-file", help="or a file holding it")
        p.add_argument("--ca-file", help="https: a certificate to trust")
        if name == "status":
            p.add_argument("--json", action="store_true")
        p.set_defaults(func=fn)
    t = rs.add_parser("token", help="print a fresh random token", description="Print a fresh 256-bit token.")
    t.set_defaults(func=cmd_token)
