"""``collabtask keys gen | roster``: identity keys and team rosters (docs/security.md).

``keys gen --id ID --out DIR`` writes ``DIR/ID.key`` (the private key, mode
0600) and ``DIR/ID.pub`` (id and public key, safe to share) and prints the
public key.  ``keys roster --team NAME KEYFILE... --out roster.toml
[--revoke KEYFILE|KEY ...]`` builds a roster from key files (``.pub`` or
``.key``); a revoked entry is a key file or a base64/hex public key.

The keys and rosters themselves are :mod:`collabtask.protocol`'s, which
reads key files but writes none (it is sans-IO): files are written here, in
the command-line layer.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collabtask.protocol import Identity

__all__ = ["configure", "run", "save_identity"]


def save_identity(identity: Identity, path: str | Path) -> None:
    """Write ``identity``'s key file readable by its owner only (0600), refusing to overwrite.

    Raises ``FileExistsError`` if ``path`` exists.
    """
    fd = os.open(Path(path), os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(identity.to_toml())


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="keys_command", metavar="ACTION", required=True)
    gen = sub.add_parser(
        "gen", help="generate a node identity key", description="generate a node identity key"
    )
    gen.add_argument("--id", required=True, dest="node_id", help="node id (1..64 characters)")
    gen.add_argument("--out", required=True, metavar="DIR", help="directory for ID.key and ID.pub")
    roster = sub.add_parser(
        "roster", help="build a team roster from key files", description="build a team roster"
    )
    roster.add_argument("--team", required=True, help="team name")
    roster.add_argument("keyfiles", nargs="+", metavar="KEYFILE", help="members' .pub/.key files")
    roster.add_argument("--out", required=True, metavar="FILE", help="roster file to write (TOML)")
    roster.add_argument(
        "--revoke",
        action="append",
        default=[],
        metavar="KEYFILE|KEY",
        help="revoke a key (a key file, or a base64/hex public key); repeatable",
    )


def run(args: argparse.Namespace) -> int:
    from collabtask.protocol import KeyFileError, RosterError

    try:
        if args.keys_command == "gen":
            return _gen(args)
        return _roster(args)
    except (KeyFileError, RosterError) as exc:
        print(f"collabtask keys: error: {exc}", file=sys.stderr)
        return 2


def _gen(args: argparse.Namespace) -> int:
    from collabtask.protocol import Identity, encode_key

    node_id: str = args.node_id
    if not 1 <= len(node_id) <= 64 or "/" in node_id or node_id.startswith("."):
        print(f"collabtask keys: error: --id: invalid node id {node_id!r}", file=sys.stderr)
        return 2
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"collabtask keys: error: --out {out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    key_path, pub_path = out / f"{node_id}.key", out / f"{node_id}.pub"
    ident = Identity.generate(node_id)
    try:
        save_identity(ident, key_path)
    except FileExistsError:
        print(f"collabtask keys: error: {key_path}: exists; not overwriting", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"collabtask keys: error: {key_path}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    public = encode_key(ident.public_key)
    pub_path.write_text(f'id = "{node_id}"\npublic_key = "{public}"\n', encoding="utf-8")
    print(public)
    print(f"wrote {key_path} (private, 0600) and {pub_path}", file=sys.stderr)
    return 0


def _roster(args: argparse.Namespace) -> int:
    from collabtask.protocol import KeyFileError, Roster, decode_key, load_public_key_file

    members: dict[str, bytes] = {}
    for path in args.keyfiles:
        node_id, key = load_public_key_file(path)
        if node_id in members:
            raise KeyFileError(f"{path}: id: duplicate member {node_id!r}")
        members[node_id] = key
    revoked: set[bytes] = set()
    for item in args.revoke:
        if Path(item).is_file():
            revoked.add(load_public_key_file(item)[1])
            continue
        try:
            revoked.add(decode_key(item))
        except ValueError as exc:
            looks_like_path = "/" in item or item.endswith((".pub", ".key"))
            why = "no such key file" if looks_like_path else str(exc)
            print(f"collabtask keys: error: --revoke {item!r}: {why}", file=sys.stderr)
            return 2
    roster = Roster(args.team, members, frozenset(revoked))
    out = Path(args.out)
    try:
        out.write_text(roster.to_toml(), encoding="utf-8")
    except OSError as exc:
        print(f"collabtask keys: error: --out {out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}: team {args.team!r}, {len(members)} members, {len(revoked)} revoked")
    return 0
