"""``collabtask team``: start a local team of vehicle processes for trying it out.

Vehicles ``v0 .. v{N-1}`` start evenly spread on a circle of ``--radius``
metres around ``--center``, each heading for the centre (deterministic), all
sharing one team epoch so that their mission clocks agree.  Over Zenoh every
vehicle listens on ``tcp/127.0.0.1:<port-base + i>`` and connects to the
others.  The command prints how to inject a task, then waits; Ctrl-C (or
SIGTERM) stops every vehicle cleanly.

Secure by default (docs/security.md): the team makes an Ed25519 identity for
each vehicle and two for operators (``op`` for ``collabtask inject``,
``console`` for ``collabtask console``) in ``<journal dir>/keys/``, and a
roster of them all, and prints the exact ``inject`` and ``console`` command
lines that use them.  Keys already there (a team restarted on the same
``--journal-dir``) are kept.  ``--insecure`` runs the vehicles without
authentication, as before.

With ``--origin LAT,LON[,ALT]`` the team is geographic (docs/geography.md):
every vehicle and the printed ``inject`` declare the origin, vehicles start
at ``geo:`` positions with true bearings, and ``--center`` may be given as
``geo:LAT,LON`` too.
"""

from __future__ import annotations

import argparse
import math
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from collabtask import argtypes
from collabtask.geo import Frame, GeoPoint, format_geo

__all__ = ["OPERATORS", "configure", "make_keys", "positions", "run", "zenoh_endpoints"]

PROG = "collabtask team"

OPERATORS = ("op", "console")
"""Operator identities a team makes besides its vehicles': one for ``inject``, one for
``console`` (two processes must not share an id: their sequence numbers would collide)."""


def configure(p: argparse.ArgumentParser) -> None:
    from ._options import add_node_config_args, add_transport_args

    p.add_argument("--size", default="5", help="number of vehicles (default 5)")
    p.add_argument(
        "--kind", type=argtypes.vehicle_kind, default="ucav", help="vehicle kind (default ucav)"
    )
    p.add_argument(
        "--center",
        default="0,0",
        metavar="X,Y | geo:LAT,LON",
        help="team centre: metres (default 0,0: the origin, with --origin), or a WGS84 "
        "position (needs --origin)",
    )
    p.add_argument("--radius", default="3000", help="start circle radius in metres (default 3000)")
    p.add_argument(
        "--journal-dir", metavar="DIR", help="journals here (default: a temporary directory)"
    )
    p.add_argument(
        "--zenoh-port-base", default="17447", help="first zenoh listen port (default 17447)"
    )
    p.add_argument(
        "--executor",
        choices=("auto", "flight", "static"),
        default="auto",
        help="see collabtask node",
    )
    p.add_argument(
        "--insecure",
        action="store_true",
        help="run the vehicles without authentication (default: make keys and a roster)",
    )
    add_transport_args(p)
    add_node_config_args(p)


def positions(
    n: int, center: tuple[float, float], radius: float
) -> list[tuple[float, float, float]]:
    """``n`` start poses evenly on a circle, each heading for the centre."""
    out = []
    for i in range(n):
        a = 2 * math.pi * i / n
        x, y = center[0] + radius * math.cos(a), center[1] + radius * math.sin(a)
        heading = (math.degrees(a) + 180.0) % 360.0
        out.append((round(x, 1), round(y, 1), round(heading, 1)))
    return out


def _pose_argv(frame: Frame | None, x: float, y: float, heading: float) -> list[str]:
    """``node --at`` for a start pose: metres and the paper's heading, or WGS84 and a bearing."""
    if frame is None:
        return [f"--at={x},{y},{heading}"]
    bearing = round(frame.bearing_at(x, y, heading), 1) % 360.0
    return [f"--at={format_geo(frame.from_plane(x, y))}", f"--bearing={bearing:g}"]


def zenoh_endpoints(n: int, base: int) -> list[str]:
    """The listen endpoint of each of ``n`` local vehicles."""
    return [f"tcp/127.0.0.1:{base + i}" for i in range(n)]


def make_keys(keys: Path, members: list[str], team: str) -> Path:
    """Identity files ``keys/<id>.key`` (kept if present) and ``keys/roster.toml`` of them all."""
    from collabtask.protocol import Identity, KeyFileError, Roster, load_identity

    from .keys_cli import save_identity

    keys.mkdir(parents=True, exist_ok=True)
    public: dict[str, bytes] = {}
    for m in members:
        path = keys / f"{m}.key"
        if path.exists():
            ident = load_identity(path)
            if ident.node_id != m:
                raise KeyFileError(f"{path}: id: {ident.node_id!r}'s key, expected {m!r}'s")
        else:
            ident = Identity.generate(m)
            save_identity(ident, path)
        public[m] = ident.public_key
    roster = keys / "roster.toml"
    roster.write_text(Roster(team, public, frozenset()).to_toml(), encoding="utf-8")
    return roster


def _console_argv(args: argparse.Namespace, epoch: str, endpoints: list[str]) -> list[str]:
    """``collabtask console`` bound to this team (its web server keeps ``--port``'s default)."""
    out = ["collabtask", "console", "--transport", args.transport]
    if args.transport == "udp":
        out += ["--group", args.group, "--udp-port", str(args.port), "--interface", args.interface]
        out += ["--ttl", str(args.ttl)]
    else:
        out += ["--team", args.team, "--zenoh-mode", args.zenoh_mode]
        out += ["--connect", ",".join(endpoints)]
    return [*out, "--epoch", epoch]


def _transport_argv(args: argparse.Namespace) -> list[str]:
    out = ["--transport", args.transport]
    if args.transport == "udp":
        out += ["--group", args.group, "--port", str(args.port), "--interface", args.interface]
        out += ["--ttl", str(args.ttl)]
    else:
        out += ["--team", args.team, "--zenoh-mode", args.zenoh_mode]
    return out


def run(args: argparse.Namespace) -> int:
    from ._options import (
        UsageError,
        fail,
        node_config,
        parse_floats,
        parse_origin,
        parse_target,
        transport_from_args,
    )

    try:
        size = int(parse_floats(args.size, 1, "--size", "N")[0])
        if not 1 <= size <= 64 or str(size) != args.size.strip():
            raise UsageError(f"--size: expected an integer 1..64, got {args.size!r}")
        origin = parse_origin(args.origin)
        center = parse_target(args.center, origin, "--center")
        radius = parse_floats(args.radius, 1, "--radius", "METRES")[0]
        base = int(parse_floats(args.zenoh_port_base, 1, "--zenoh-port-base", "PORT")[0])
        if not 1024 <= base <= 65535 - size:
            raise UsageError(f"--zenoh-port-base: expected 1024..{65535 - size}, got {base}")
        node_config(args)  # validate before starting anything
        transport_from_args(args, "v0")
    except UsageError as exc:
        return fail(PROG, exc)
    if args.journal_dir:
        jdir = Path(args.journal_dir)
        jdir.mkdir(parents=True, exist_ok=True)
        return _fly(args, jdir, size, origin, center, radius, base)
    # A directory of our own making: nobody can restart from it once the team is
    # gone, so it goes with the team, however the team ends.
    jdir = Path(tempfile.mkdtemp(prefix="collabtask-team-"))
    try:
        return _fly(args, jdir, size, origin, center, radius, base)
    finally:
        shutil.rmtree(jdir, ignore_errors=True)


def _fly(
    args: argparse.Namespace,
    jdir: Path,
    size: int,
    origin: GeoPoint | None,
    center: tuple[float, float] | GeoPoint,
    radius: float,
    base: int,
) -> int:
    """Start the vehicles, print how to reach them, wait until stopped or all exited."""
    from ._options import INSECURE_WARNING, config_argv, fail

    epoch = repr(time.time()) if args.epoch is None else args.epoch
    endpoints = zenoh_endpoints(size, base)
    common = [*_transport_argv(args), "--epoch", epoch]
    vehicles = [f"v{i}" for i in range(size)]
    auth: dict[str, list[str]] = {}
    if args.insecure:
        auth = {m: ["--insecure"] for m in [*vehicles, *OPERATORS]}
    else:
        from collabtask.protocol import KeyFileError, RosterError

        keys = jdir / "keys"
        try:
            roster = make_keys(keys, [*vehicles, *OPERATORS], "local")
        except (KeyFileError, RosterError, OSError) as exc:
            return fail(PROG, exc)  # the message names the file
        auth = {
            m: ["--identity", str(keys / f"{m}.key"), "--roster", str(roster)]
            for m in [*vehicles, *OPERATORS]
        }
    frame = None if origin is None else Frame(origin)
    if isinstance(center, GeoPoint):
        assert frame is not None  # parse_target refuses geo: without an origin
        cx, cy = frame.to_plane(center)
    else:
        cx, cy = center
    procs: list[subprocess.Popen[bytes]] = []
    for i, (x, y, h) in enumerate(positions(size, (cx, cy), radius)):
        argv = [sys.executable, "-m", "collabtask", "node", "--id", f"v{i}", "--kind", args.kind]
        argv += ["--executor", args.executor]
        argv += [*_pose_argv(frame, x, y, h), "--journal", str(jdir / f"v{i}.db"), *common]
        argv += [*config_argv(args), *auth[f"v{i}"]]
        if args.transport == "zenoh":
            argv += ["--listen", endpoints[i]]
            others = [e for j, e in enumerate(endpoints) if j != i]
            if others:
                argv += ["--connect", ",".join(others)]
        procs.append(subprocess.Popen(argv))
    if frame is None:
        inject = ["collabtask", "inject", "three-phase", f"--at={cx},{cy}", *common]
    else:
        at = format_geo(frame.from_plane(cx, cy))
        inject = ["collabtask", "inject", "three-phase", f"--at={at}", *common]
        inject.append(f"--origin={args.origin}")
    if args.transport == "zenoh":
        inject += ["--connect", ",".join(endpoints)]
    inject += auth["op"]
    console = [*_console_argv(args, epoch, endpoints), *auth["console"]]
    print(f"{PROG}: {size} vehicles running, journals in {jdir}", file=sys.stderr)
    if args.insecure:
        print(f"{PROG}: {INSECURE_WARNING}", file=sys.stderr)
    else:
        print(
            f"{PROG}: authenticated: keys and roster in {jdir / 'keys'} "
            f"(operators {', '.join(OPERATORS)})",
            file=sys.stderr,
        )
    print(f"{PROG}: inject a task with:\n  {shlex.join(inject)}", file=sys.stderr)
    print(f"{PROG}: watch it with:\n  {shlex.join(console)}", file=sys.stderr)

    stopping = False

    def stop(signum: int, frame: object) -> None:
        nonlocal stopping
        stopping = True

    old = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        while not stopping and any(p.poll() is None for p in procs):
            time.sleep(0.2)
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:  # pragma: no cover - a wedged child
                p.kill()
        for signum, handler in old.items():
            signal.signal(signum, handler)
    failed = [i for i, p in enumerate(procs) if p.returncode not in (0, -signal.SIGTERM)]
    if failed and not stopping:
        print(
            f"{PROG}: vehicles {', '.join(f'v{i}' for i in failed)} exited with errors",
            file=sys.stderr,
        )
        return 1
    return 0
