"""A Zenoh router in its own process, for soak runs: ``python -m gloved.soak.router ENDPOINT``.

Where ``zenohd`` is installed the soak uses it; otherwise this opens a Zenoh session in
``router`` mode, which runs the same router code inside zenoh-python. It listens on ENDPOINT
(``tcp/127.0.0.1:<port>``) only, with multicast and gossip scouting off, prints ``ready`` on
stdout once listening, and exits 0 on SIGTERM or SIGINT (the soak kills it with SIGKILL to play
a router that goes away without warning). Closing the session is given :data:`CLOSE_S`: when
the soak itself is killed, its parent-death signal reaches the router while every peer goes at
once, and a close that waits on them must not keep the router alive after the soak.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import threading
from collections.abc import Sequence

#: seconds the router's session may take to close after SIGTERM before the process exits anyway
CLOSE_S = 5.0


def router_config(endpoint: str):  # -> zenoh.Config (zenoh imported lazily)
    """Router-mode config listening on ``endpoint`` only, no scouting, no plugins."""
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    # as the daemon does (daemon/config.py TX_QUEUE_BATCHES): Zenoh's default 2 batches per
    # priority drop express messages when the router's tx thread is off-CPU for a millisecond
    for prio in ("real_time", "interactive_high", "interactive_low", "data_high", "data"):
        conf.insert_json5(f"transport/link/tx/queue/size/{prio}", "16")
    return conf


def command(endpoint: str, python: str = sys.executable) -> list[str]:
    """The argv of a router on ``endpoint``: ``zenohd`` when installed, else this module."""
    zenohd = shutil.which("zenohd")
    if zenohd:
        return [zenohd, "--no-multicast-scouting", "-l", endpoint]
    return [python, "-m", "gloved.soak.router", endpoint]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m gloved.soak.router", description=__doc__)
    parser.add_argument("endpoint", help="listen endpoint, e.g. tcp/127.0.0.1:17447")
    args = parser.parse_args(argv)
    import zenoh

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    session = zenoh.open(router_config(args.endpoint))
    print("ready", flush=True)
    stop.wait()
    closer = threading.Thread(target=session.close, name="close", daemon=True)
    closer.start()
    closer.join(CLOSE_S)
    if closer.is_alive():
        print(f"router: the session did not close in {CLOSE_S:g} s; exiting", file=sys.stderr,
              flush=True)  # fmt: skip
        os._exit(0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
