"""What a Ray task runs on a worker: one `penumbra render --samples A..B --partial` call.

Kept free of Ray imports at module level so it can be tested (and run) without a cluster.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .plan import corrupt_bytes, materialize_binary, materialize_scene, take_fault


class ChunkFailed(RuntimeError):
    """The penumbra process failed (Ray retries the task)."""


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


def node_name() -> str:
    try:
        import ray

        return ray.util.get_node_ip_address()
    except Exception:  # noqa: BLE001 - not in a Ray worker
        return socket.gethostname()


def run_chunk(job: dict, scene: dict | None, binary: dict | None, faults: dict | None) -> dict:
    """Renders samples job["a"]..job["b"] and returns {"data": partial bytes, ...}.

    `scene` / `binary` are shipped bundles (or None: use job["scene"] / job["binary"] as paths
    valid on this worker). `faults` are the test hooks (see `plan.Faults`).
    """
    t0 = time.monotonic()
    exe = str(materialize_binary(binary, cache_dir())) if binary else job["binary"]
    scene_path = str(materialize_scene(scene, cache_dir())) if scene else job["scene"]
    fault = take_fault(faults, job["key"])
    if fault == "fail_once":
        raise ChunkFailed(f"test hook --fail-once: chunk {job['key']} fails on its first attempt")
    with tempfile.TemporaryDirectory(prefix="penumbra-chunk-") as d:
        out = Path(d) / "part.exr"
        cmd = [exe, "render", scene_path, "--samples", f"{job['a']}..{job['b']}", "--partial", str(out), "--quiet"]
        cmd += list(job.get("args", []))
        proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=_die_with_parent, text=True
        )
        if fault == "kill_once":
            # The worker process dies mid-render, as if killed by hand or by the OOM killer.
            time.sleep(0.2)
            os.kill(os.getpid(), signal.SIGKILL)
        stdout, stderr = proc.communicate()
        if proc.returncode != 0:
            raise ChunkFailed(
                f"chunk {job['key']} (samples {job['a']}..{job['b']}): `{' '.join(cmd)}` exited with "
                f"{proc.returncode}: {stderr.strip() or stdout.strip()}"
            )
        data = out.read_bytes()
    if fault == "corrupt_once":
        data = corrupt_bytes(data)
    return {
        "key": job["key"],
        "data": data,
        "node": node_name(),
        "pid": os.getpid(),
        "seconds": time.monotonic() - t0,
    }
