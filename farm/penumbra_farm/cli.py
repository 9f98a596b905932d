"""`penumbra-farm`: the command line."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .driver import Farm, FarmError


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="penumbra-farm",
        description=(
            "Render a Penumbra scene on a Ray cluster: samples [0, SPP) are split into chunks, each "
            "rendered by `penumbra render --samples A..B --partial` in a Ray task, verified and merged. "
            "The image is bit-identical to a single `penumbra render --spp SPP`. With --noise X, adaptive "
            "rounds are split by tiles instead (bit-identical to `penumbra render --noise X`)."
        ),
    )
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--spp", type=int, help="samples per pixel of the finished image (with --noise: the most a pixel gets)")
    p.add_argument(
        "--noise",
        type=float,
        help="adaptive: render rounds until the estimated relative error is at most X (e.g. 0.01); each round's "
        "tiles are split into --chunks tasks and merged before the next round",
    )
    p.add_argument("--chunks", type=int, default=16, help="number of tasks per frame, or per round with --noise (default 16)")
    p.add_argument("--out", "-o", help="output PNG (per frame: NAME_0000.png, or use {frame:04d} in the name)")
    p.add_argument("--exr", help="output linear EXR (named per frame like --out)")
    g = p.add_argument_group("render settings (passed to penumbra render)")
    g.add_argument("--width", type=int)
    g.add_argument("--height", type=int)
    g.add_argument("--seed", type=int)
    g.add_argument("--sampler")
    g.add_argument("--integrator")
    g.add_argument("--max-depth", type=int)
    g.add_argument("--exposure", type=float, default=0.0, help="PNG exposure in stops")
    g.add_argument("--tonemap", default="clamp", help="PNG tone curve: clamp or reinhard")
    g.add_argument("--shutter", help="shutter interval OPEN..CLOSE of a single frame (default: the scene's)")
    a = p.add_argument_group("animation")
    a.add_argument("--frames", type=int, default=1, help="render N successive frames (default 1)")
    a.add_argument("--frame-shutter", type=float, help="shutter length D of each frame")
    a.add_argument("--frame-start", type=float, default=0.0, help="shutter opening of frame 0 (default 0)")
    a.add_argument("--frame-interval", type=float, help="time between frame openings (default: D)")
    c = p.add_argument_group("cluster")
    c.add_argument(
        "--address",
        help="Ray cluster: `auto` (running on this machine), HOST:PORT (GCS), ray://HOST:10001 (Ray Client); "
        "default: $RAY_ADDRESS, else a Ray instance started on this machine",
    )
    c.add_argument("--node-ip-address", help="this machine's address in the cluster (e.g. 127.0.0.2 for a loopback test cluster)")
    c.add_argument("--num-cpus", type=int, help="CPUs of the Ray instance started when no --address is given")
    c.add_argument("--cpus-per-task", type=float, default=1, help="Ray CPUs reserved per chunk (default 1)")
    c.add_argument("--threads-per-task", type=int, help="penumbra --threads per chunk (default: --cpus-per-task)")
    c.add_argument("--max-retries", type=int, default=3, help="Ray retries of a failed or lost task (default 3)")
    c.add_argument("--max-attempts", type=int, default=4, help="driver resubmissions of a chunk before giving up (default 4)")
    c.add_argument(
        "--chunk-timeout",
        type=float,
        default=3600.0,
        help="seconds a chunk's render may run before it is killed and retried (default 3600; 0: no limit)",
    )
    c.add_argument("--no-spread", dest="spread", action="store_false", help="let Ray pack tasks instead of spreading them over nodes")
    b = p.add_argument_group("binary and scene on the workers")
    b.add_argument("--binary", help="penumbra binary the driver runs (default: $PENUMBRA_BIN, else `penumbra` on PATH)")
    b.add_argument(
        "--worker-binary",
        help="penumbra binary the workers run: a path valid on every worker, or a name on their PATH "
        "(default: the driver's binary's absolute path)",
    )
    b.add_argument("--ship-binary", action="store_true", help="send the driver's binary to the workers through Ray instead")
    b.add_argument(
        "--no-ship-scene",
        dest="ship_scene",
        action="store_false",
        help="workers read the scene at its absolute path (a shared filesystem) instead of getting a copy through Ray",
    )
    b.add_argument(
        "--no-ship-code",
        dest="ship_code",
        action="store_false",
        help="do not send the penumbra_farm package to the workers (it must be installed there)",
    )
    m = p.add_argument_group("merging and files")
    m.add_argument("--workdir", help="folder for partials (default: a temporary folder, removed on success)")
    m.add_argument("--keep-partials", action="store_true", help="keep every chunk's partial in --workdir")
    m.add_argument(
        "--resume",
        action="store_true",
        help="take up the verified partials an interrupted run left in --workdir (same scene and options)",
    )
    m.add_argument("--merge-batch", type=int, default=8, help="merge arrived partials in batches of N (default 8)")
    m.add_argument("--merge-interval", type=float, default=10.0, help="... or at least every S seconds (default 10)")
    t = p.add_argument_group("fault injection (tests)")
    t.add_argument("--fail-once", action="append", default=[], metavar="CHUNK", help="chunk K (or FRAME:K) raises on its first attempt")
    t.add_argument("--kill-once", action="append", default=[], metavar="CHUNK", help="chunk's worker process is SIGKILLed mid-render on its first attempt")
    t.add_argument("--corrupt-once", action="append", default=[], metavar="CHUNK", help="chunk returns a corrupted partial on its first attempt")
    t.add_argument("--hang-once", action="append", default=[], metavar="CHUNK", help="chunk's render process hangs on its first attempt (until --chunk-timeout)")
    t.add_argument("--disk-full-once", action="append", default=[], metavar="CHUNK", help="chunk's render finds the disk full on its first attempt")
    t.add_argument("--fault-dir", help="marker folder of the fault hooks, visible to every worker (default: WORKDIR/faults)")
    p.add_argument("--quiet", "-q", action="store_true", help="print only errors")
    return p


def connect(ray, o) -> None:
    kwargs: dict = {"logging_level": "WARNING", "log_to_driver": True}
    if o.ship_code:
        kwargs["runtime_env"] = {"py_modules": [str(Path(__file__).resolve().parent)]}
    if o.node_ip_address:
        kwargs["_node_ip_address"] = o.node_ip_address
    address = o.address or os.environ.get("RAY_ADDRESS")
    if address:
        ray.init(address=address, **kwargs)
    else:
        # A Ray instance of this machine alone: on Linux it listens on a loopback address (Ray
        # would otherwise pick the machine's external address; it rewrites 127.0.0.1 to it).
        if not o.node_ip_address and sys.platform.startswith("linux"):
            kwargs["_node_ip_address"] = "127.0.0.2"
        ray.init(num_cpus=o.num_cpus, include_dashboard=False, **kwargs)


def main(argv: list[str] | None = None) -> int:
    o = parser().parse_args(argv)
    if not o.out and not o.exr:
        print("penumbra-farm: error: nothing to write: give --out image.png and/or --exr image.exr", file=sys.stderr)
        return 2
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        farm = Farm(o, log=(lambda m: None) if o.quiet else None)
    except (FarmError, ValueError, OSError) as e:
        print(f"penumbra-farm: error: {e}", file=sys.stderr)
        return 1
    ok = False
    try:
        import ray

        connect(ray, o)
        try:
            farm.run(ray)
        finally:
            ray.shutdown()
        ok = True
        return 0
    except (FarmError, ValueError, OSError) as e:
        print(f"penumbra-farm: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("penumbra-farm: interrupted", file=sys.stderr)
        return 130
    finally:
        farm.cleanup(ok)


if __name__ == "__main__":
    sys.exit(main())
