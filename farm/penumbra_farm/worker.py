"""What a Ray task runs on a worker: one `penumbra render --samples A..B --partial` call, or in
adaptive mode one round's share of tiles, `penumbra render --noise X --tiles K/N [--resume
STATE] --partial`.

Kept free of Ray imports at module level so it can be tested (and run) without a cluster.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from .plan import corrupt_bytes, materialize_binary, materialize_scene, take_fault


class ChunkFailed(RuntimeError):
    """The penumbra process failed or hung past the chunk's timeout (Ray retries the task)."""


class DiskFull(RuntimeError):
    """The chunk's partial could not be written: the worker's disk is full (or over quota).
    Ray does not retry it (the same node would fail again); the driver resubmits the chunk to
    another node, which it reads from the `[disk full on node ID]` mark in the message."""


# What penumbra prints when the partial cannot be written for lack of space.
NO_SPACE = ("No space left on device", "Disk quota exceeded", "File too large")

# Seconds a chunk may outlive its timeout outside the penumbra process (shipping the scene,
# reading the partial) before its worker process is ended.
WATCHDOG_GRACE = 60.0


class Watchdog:
    """Ends a task stuck outside its penumbra process (a hung read of a shared filesystem, a
    deadlock): after `seconds`, `expire` runs (by default the worker process exits, which Ray
    treats as a lost worker and retries). A hung penumbra process itself is killed earlier by
    the chunk's timeout."""

    def __init__(self, seconds: float | None, expire=None):
        self.timer = None
        if seconds is not None:
            self.timer = threading.Timer(seconds, expire or (lambda: os._exit(75)))
            self.timer.daemon = True

    def __enter__(self):
        if self.timer:
            self.timer.start()
        return self

    def __exit__(self, *exc):
        if self.timer:
            self.timer.cancel()
        return False


def _limit_file_size(limit: int):  # pragma: no cover - runs in the child
    """The --disk-full-once hook: the render may write at most `limit` bytes per file, as on a
    full disk (SIGXFSZ ignored, so writes fail with EFBIG instead of killing the process)."""
    import resource

    def apply():
        _die_with_parent()
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    """Linux: the penumbra process is killed when the worker running it dies, so a killed
    worker leaves no orphan render behind."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
        except OSError:
            pass


def cache_dir() -> Path:
    """Where shipped scenes and binaries are unpacked on a node."""
    return Path(os.environ.get("PENUMBRA_FARM_CACHE", Path(tempfile.gettempdir()) / "penumbra-farm-cache"))


def node_id() -> str:
    """This node's Ray id (what the driver names to avoid a node), else the host name."""
    try:
        import ray

        # Asked outside a Ray worker, the runtime context would start a local Ray instance.
        if ray.is_initialized():
            return ray.get_runtime_context().get_node_id()
    except Exception:  # noqa: BLE001 - not in a Ray worker
        pass
    return socket.gethostname()


def node_name() -> str:
    try:
        import ray

        return ray.util.get_node_ip_address()
    except Exception:  # noqa: BLE001 - not in a Ray worker
        return socket.gethostname()


def run_chunk(
    job: dict, scene: dict | None, binary: dict | None, faults: dict | None, state: bytes | None = None
) -> dict:
    """Renders samples job["a"]..job["b"] (adaptive: share job["tiles"] of the round after
    `state`, the bytes of the state partial, or of round 1 without it) and returns
    {"data": partial bytes, ...}.

    `scene` / `binary` are shipped bundles (or None: use job["scene"] / job["binary"] as paths
    valid on this worker). `faults` are the test hooks (see `plan.Faults`).
    """
    t0 = time.monotonic()
    timeout = job.get("timeout")
    with Watchdog(None if timeout is None else timeout + WATCHDOG_GRACE):
        data = _render(job, scene, binary, faults, timeout, state)
    fault = data.pop("fault")
    if fault == "corrupt_once":
        data["data"] = corrupt_bytes(data["data"])
    return {
        "key": job["key"],
        "data": data["data"],
        "node": node_name(),
        "pid": os.getpid(),
        "seconds": time.monotonic() - t0,
    }


def _render(
    job: dict, scene: dict | None, binary: dict | None, faults: dict | None, timeout: float | None, state: bytes | None
) -> dict:
    """Runs the penumbra process of one chunk attempt; returns {"data": partial bytes, "fault"}."""
    exe = str(materialize_binary(binary, cache_dir())) if binary else job["binary"]
    scene_path = str(materialize_scene(scene, cache_dir())) if scene else job["scene"]
    fault = take_fault(faults, job["key"])
    adaptive = "tiles" in job
    what = f"chunk {job['key']} " + (f"(tiles {job['tiles']})" if adaptive else f"(samples {job['a']}..{job['b']})")
    if fault == "fail_once":
        raise ChunkFailed(f"test hook --fail-once: chunk {job['key']} fails on its first attempt")
    with tempfile.TemporaryDirectory(prefix="penumbra-chunk-") as d:
        out = Path(d) / "part.exr"
        if adaptive:
            cmd = [exe, "render", scene_path, "--tiles", job["tiles"], "--partial", str(out), "--quiet"]
            if state is not None:
                resume = Path(d) / "state.exr"
                resume.write_bytes(state)
                cmd += ["--resume", str(resume)]
        else:
            cmd = [exe, "render", scene_path, "--samples", f"{job['a']}..{job['b']}", "--partial", str(out), "--quiet"]
        cmd += list(job.get("args", []))
        run = cmd
        if fault == "hang_once":
            # A render process that never ends (a deadlock, a hung filesystem read).
            run = [sys.executable, "-c", "import time; time.sleep(86400)"]
        preexec = _limit_file_size(512) if fault == "disk_full_once" else _die_with_parent
        proc = subprocess.Popen(run, stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=preexec, text=True)
        if fault == "kill_once":
            # The worker process dies mid-render, as if killed by hand or by the OOM killer.
            time.sleep(0.2)
            os.kill(os.getpid(), signal.SIGKILL)
        try:
            stdout, stderr = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            raise ChunkFailed(
                f"{what} timed out after {timeout:g} s on {node_name()} (--chunk-timeout); its render process was killed"
            ) from None
        if proc.returncode != 0:
            message = stderr.strip() or stdout.strip()
            if any(s in message for s in NO_SPACE):
                raise DiskFull(
                    f"{what}: the partial could not be written on {node_name()} [disk full on node {node_id()}]: {message}"
                )
            raise ChunkFailed(f"{what}: `{' '.join(cmd)}` exited with {proc.returncode}: {message}")
        return {"data": out.read_bytes(), "fault": fault}
