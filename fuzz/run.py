"""Coverage-guided fuzzing of the codec and of Node.receive with atheris (libFuzzer).

    python3 fuzz/run.py --target decode  --runs 1000000
    python3 fuzz/run.py --target receive --seconds 60
    python3 fuzz/run.py --target receive-auth --seconds 60

``receive`` feeds a node in a realistic state (it knows tasks, is assigned and
leads: ``collabtask.sim._hostile.capture_corpus``) with libFuzzer's mutations
of genuine datagrams of every message type; ``receive-auth`` does the same to
an authenticating node with every input re-signed by a roster member (an
insider), so mutations get past the signature check.  Any exception out of
``decode`` other than ``WireError``, or any exception out of ``receive``, is a
crash: libFuzzer stops and writes the input to ``crash-*``.  ``pip install
atheris`` (optional dependency; 3.0.0 installs from a wheel on Python 3.11).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
from pathlib import Path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--target", choices=("decode", "receive", "receive-auth"), default="receive"
    )
    parser.add_argument("--seconds", type=int, default=0, help="time budget (0: none)")
    parser.add_argument("--runs", type=int, default=0, help="number of inputs (0: none)")
    args, extra = parser.parse_known_args()
    try:
        import atheris
    except ImportError:
        print("fuzz/run.py: error: atheris is not installed (pip install atheris)", file=sys.stderr)
        return 2
    with atheris.instrument_imports():
        import msgspec

        from collabtask.protocol import (
            Ed25519Authenticator,
            Identity,
            Roster,
            WireError,
            decode,
            encode,
        )
        from collabtask.sim._hostile import capture_corpus

    corpus, nodes = capture_corpus()
    node = nodes["v1"]
    insider = Identity.from_seed("v2", "fuzz")
    if args.target == "receive-auth":
        me = Identity.from_seed("v1", "fuzz")
        node.authenticator = Ed25519Authenticator(me, Roster.of("t", [me, insider]))
    seq = [0]

    def one_input(data: bytes) -> None:
        if args.target == "decode":
            with contextlib.suppress(WireError):
                decode(data)
            return
        if args.target == "receive-auth":
            try:
                env = decode(data)
                seq[0] += 1
                env = msgspec.structs.replace(env, sender="v2", seq=seq[0], sent_at=20.0, auth=b"")
                data = encode(
                    msgspec.structs.replace(env, auth=insider.private_key.sign(encode(env)))
                )
            except (WireError, ValueError):
                pass
        node.receive(data, 20.0)
        node.messages_to_send()
        while node.next_event() is not None:
            pass

    seeds = Path(tempfile.mkdtemp(prefix="collabtask-fuzz-"))
    for kind, items in corpus.items():
        for i, d in enumerate(items):
            (seeds / f"{kind}-{i}").write_bytes(d)
    argv = [sys.argv[0], str(seeds), "-max_len=1200", *extra]
    if args.seconds:
        argv.append(f"-max_total_time={args.seconds}")
    if args.runs:
        argv.append(f"-runs={args.runs}")
    atheris.Setup(argv, one_input)
    atheris.Fuzz()
    return 0


if __name__ == "__main__":
    sys.exit(main())
