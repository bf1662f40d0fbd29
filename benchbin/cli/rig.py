"""``benchbin rig serve|status|stop|release|token``: the rig server, a few calls to one, and the
operator's release of a trial."""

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
    folder = Path(args.state_dir) if args.state_dir else _default_state_dir(args.driver)
    state = folder / "state.jsonl"
    if args.fresh and state.exists():
        kept = state.with_name(f"state-{time.strftime('%Y%m%d-%H%M%S')}.jsonl")
        state.rename(kept)
        print(f"benchbin rig: previous journal kept as {kept}", file=sys.stderr)
    return folder


def cmd_serve(args) -> int:
    from ..cell.auth import check_bind, server_token
    from ..rig.console import Console
    from ..rig.drivers import make_driver
    from ..rig.server import open_server
    from ..cell.pose_limits import parse_width_range
    from ..cell.workspace import parse_box

    token = server_token(args.token_file)  # before anything else: no token, no server
    if (args.cert is None) != (args.key is None):
        raise InputError("--cert and --key go together (TLS needs both)")
    check_bind(args.host, args.cert is not None, args.allow_insecure_remote)  # before a driver touches hardware
    box = parse_box(args.workspace) if args.workspace else None
    widths = parse_width_range(args.gripper_width_m) if args.gripper_width_m else None
    driver = make_driver(args.driver, _params(args), Console(sys.stdin, sys.stderr))
    try:
        server = open_server(
            driver,
            token,
            _state_dir(args),
            box,
            gripper_width_m=widths,
            max_tilt_deg=args.max_tilt_deg,
            lease_idle_s=args.lease_idle_s,
            host=args.host,
            port=args.port,
            cert=args.cert,
            key=args.key,
            allow_insecure_remote=args.allow_insecure_remote,
            max_request_bytes=args.max_request_bytes,
            request_timeout_s=args.request_timeout_s,
            max_connections=args.max_connections,
        )
    except BaseException:
        driver.close()
        raise
    print(
        f"benchbin rig: driver {args.driver} serving on {server.url} (state in {server.service.state.folder}, "
        f"workspace box {server.service.workspace.describe()}, {server.service.limits.describe()})",
        file=sys.stderr,
        flush=True,
    )
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print("benchbin rig: stopped", file=sys.stderr)
    finally:
        server.close()
    return 0


def cmd_release(args) -> int:
    from ..rig.release import request_release

    folder = Path(args.state_dir) if args.state_dir else _default_state_dir(args.driver)
    out = request_release(folder, args.reason or "")
    r = out.get("released")
    if r is None:
        print(f"benchbin rig release: {out.get('message', 'nothing to release')} ({folder})")
    else:
        print(
            f"benchbin rig release: trial {r['key']} ({r['uid']}) released; its run cannot continue it "
            f"(logged in {folder / 'state.jsonl'})"
        )
    return 0


def _default_state_dir(driver: str | None) -> Path:
    from ..cache import cache_root

    if driver is None:
        raise InputError("give --state-dir DIR or --driver NAME (the server's default state folder)")
    return cache_root() / "rig" / driver


def _call(args, method: str, path: str) -> dict:
    from ..backends.rig.backend import client_token
    from ..backends.rig.client import RigClient, check
    from ..backends.rig.config import RigConfig
    from ..errors import first_validation_problem
    from ..cell.messages import PREFIX

    try:
        config = RigConfig(url=args.url, token_env=args.token_env, token_file=args.token_file, ca_file=args.ca_file)
    except ValueError as exc:
        raise InputError(f"--url: {first_validation_problem(exc)}") from None
    client = RigClient(config.url, client_token(config), ca_file=config.ca_file, retries=1)
    try:
        ans = client.call(method, PREFIX + path, {} if method == "POST" else None, what=PREFIX + path)
    finally:
        client.close()
    return check(ans, config.url, PREFIX + path, args.token_file or f"${args.token_env}")


def cmd_status(args) -> int:
    st = _call(args, "GET", "/status")
    if args.json:
        print(json.dumps(st, indent=2))
        return 0
    d, t = st["driver"], st.get("trial")
    print(
        f"rig at {args.url}: wire protocol {st['protocol']}, benchbin {st['benchbin']}, driver {d.get('name')} "
        f"({d.get('description', '')}){', STOPPED' if st.get('stopped') else ''}"
    )
    if t is None:
        print("  no trial under way")
    else:
        held = (
            ("ended by " + t["ended"]["by"])
            if t.get("ended")
            else ("held by its run" if t.get("held") else "its lease expired (free to take)")
        )
        print(
            f"  trial {t['key']} ({t['uid']}): {t['n_objects']} objects, {len(t['executed'])} executes, {held}"
            + (f", running {t['running']}" if t.get("running") else "")
        )
    return 0


def cmd_stop(args) -> int:
    _call(args, "POST", "/stop")
    print(f"rig at {args.url}: stopped")
    return 0


def cmd_token(args) -> int:
    from ..cell.auth import new_token

    print(new_token())
    return 0


def add_parser(sub, parser_class) -> None:
    from ..cell.auth import TOKEN_ENV
    from ..rig.lease import DEFAULT_IDLE_S
    from ..cell.pose_limits import DEFAULT_MAX_TILT_DEG
    from ..rig.server import MAX_CONNECTIONS, REQUEST_TIMEOUT_S
    from ..cell.messages import MAX_REQUEST_BYTES
    from .grasps import positive_float, positive_int

    r = sub.add_parser(
        "rig",
        help="serve a robot cell (or a simulator) to `backend: rig` runs",
        description="The physical-rig adapter: `rig serve` puts a driver behind the authenticated "
        "wire protocol (/v2/); `status` and `stop` talk to a running server, `release` ends a trial at the cell.",
    )
    rs = r.add_subparsers(dest="rig_cmd", required=True, parser_class=parser_class)
    s = rs.add_parser(
        "serve",
        help="serve a driver over HTTP(S)",
        description=f"Serve a rig driver. The bearer token comes from ${TOKEN_ENV} or --token-file "
        "(at least 16 characters; `benchbin rig token` makes one).",
    )
    s.add_argument("--driver", required=True, help="sim, replay, or a registered driver (benchbin.rig_drivers)")
    s.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1; others need TLS)")
    s.add_argument("--port", type=int, default=8765, help="port (default 8765; 0 = any free one)")
    s.add_argument("--token-file", help=f"file holding the token (mode 600), instead of ${TOKEN_ENV}")
    s.add_argument("--protocol", help="sim: the protocol whose heaps, seeds and execution model it serves")
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help="sim: --set overrides of that protocol")
    s.add_argument("--folder", help="replay: the folder of recorded depth images")
    s.add_argument("--param", action="append", metavar="KEY=VALUE", help="another driver setting (repeatable)")
    s.add_argument(
        "--workspace",
        metavar="X0,Y0,Z0,X1,Y1,Z1",
        help="robot-frame box (m) every grasp waypoint must lie in (default: the driver's; sim: the protocol's)",
    )
    s.add_argument("--state-dir", help="the server's journal (default: the benchbin cache's rig/<driver>)")
    s.add_argument("--fresh", action="store_true", help="set the previous journal aside and start with no trial")
    s.add_argument("--cert", help="TLS certificate (PEM)")
    s.add_argument("--key", help="TLS private key (PEM)")
    s.add_argument(
        "--allow-insecure-remote",
        action="store_true",
        help="allow a non-loopback --host without TLS (trusted networks only)",
    )
    s.add_argument(
        "--max-request-bytes",
        type=positive_int,
        default=MAX_REQUEST_BYTES,
        help=f"largest request body accepted (default {MAX_REQUEST_BYTES})",
    )
    s.add_argument(
        "--gripper-width-m",
        metavar="LO,HI",
        help="jaw openings (m) a grasp may ask for (default: the driver's; sim: 0 to the protocol's "
        "gripper.max_width_m)",
    )
    s.add_argument(
        "--max-tilt-deg",
        type=positive_float,
        default=DEFAULT_MAX_TILT_DEG,
        help=f"largest angle between a grasp's approach and the robot frame's -z (default {DEFAULT_MAX_TILT_DEG:g})",
    )
    s.add_argument(
        "--lease-idle-s",
        type=positive_float,
        default=DEFAULT_IDLE_S,
        help=f"a trial's lease stops holding the cell after this long without a call (default "
        f"{DEFAULT_IDLE_S:g}; never while a call runs, e.g. while the console waits)",
    )
    s.add_argument(
        "--request-timeout-s",
        type=positive_float,
        default=REQUEST_TIMEOUT_S,
        help=f"a request must arrive whole within this (default {REQUEST_TIMEOUT_S:g})",
    )
    s.add_argument(
        "--max-connections",
        type=positive_int,
        default=MAX_CONNECTIONS,
        help=f"connections served at once; more get 503 (default {MAX_CONNECTIONS})",
    )
    s.set_defaults(func=cmd_serve)
    rel = rs.add_parser(
        "release",
        help="end the cell's current trial (the operator, on the cell's machine)",
        description="End the trial that holds the cell, through the server's state folder (a "
        "running server carries it out at once; logged in its journal). The trial's "
        "run cannot continue it.",
    )
    rel.add_argument("--state-dir", help="the server's state folder")
    rel.add_argument("--driver", help="or the driver, for the default folder (the benchbin cache's rig/<driver>)")
    rel.add_argument("--reason", help="why (logged)")
    rel.set_defaults(func=cmd_release)
    for name, fn, text in (
        ("status", cmd_status, "the rig's driver and current trial"),
        ("stop", cmd_stop, "halt the rig's motion now"),
    ):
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
