"""The driver against the real penumbra binary, with an in-process stand-in for Ray (tasks run
at submission; failures surface at get, as Ray's do after its own retries)."""

import os
import socket
import subprocess
import tempfile
import threading
import types
from pathlib import Path

import pytest

from penumbra_farm import cli, worker
from penumbra_farm.driver import Farm, FarmError


class FakeRayError(Exception):
    pass


class Ref:
    """A finished task (hashable, like Ray's ObjectRef)."""

    def __init__(self, kind, value):
        self.kind, self.value = kind, value


class Affinity:
    def __init__(self, node_id, soft):
        self.node_id, self.soft = node_id, soft


class FakeRay:
    exceptions = types.SimpleNamespace(RayError=FakeRayError)
    util = types.SimpleNamespace(scheduling_strategies=types.SimpleNamespace(NodeAffinitySchedulingStrategy=Affinity))

    def __init__(self, fail_first=(), nodes=()):
        self.fail_first = set(fail_first)  # chunk keys whose first submission is lost
        self.calls = []
        self.option_calls = []
        self.node_ids = list(nodes)

    def nodes(self):
        return [{"NodeID": n, "Alive": True, "Resources": {"CPU": 1.0}} for n in self.node_ids]

    def put(self, x):
        return x

    def cluster_resources(self):
        return {"CPU": 1}

    def remote(self, fn):
        ray = self

        class Task:
            def options(self, **kw):
                ray.options = kw
                ray.option_calls.append(kw)
                return self

            def remote(self, job, *args):
                ray.calls.append(job["key"])
                if job["key"] in ray.fail_first:
                    ray.fail_first.discard(job["key"])
                    return Ref("err", FakeRayError("worker node died"))
                try:
                    return Ref("ok", fn(job, *args))
                except Exception as e:  # noqa: BLE001
                    return Ref("err", FakeRayError(str(e)))

        return Task()

    def wait(self, refs, num_returns=1, timeout=None):
        return refs[:num_returns], refs[num_returns:]

    def get(self, ref):
        if ref.kind == "err":
            raise ref.value
        return ref.value


def opts(tmp_path, scene, binary, *extra):
    if "--workdir" not in extra:  # keep the partials under pytest's tmp_path
        extra = (*extra, "--workdir", str(tmp_path / "partials"))
    return cli.parser().parse_args(
        [str(scene), "--spp", "9", "--chunks", "4", "--width", "24", "--height", "14", "--binary", binary,
         "--exr", str(tmp_path / "farm.exr"), "--out", str(tmp_path / "farm.png"), "--merge-batch", "2", *extra]
    )


def single(tmp_path, scene, binary, *extra):
    subprocess.run(
        [binary, "render", str(scene), "--spp", "9", "--width", "24", "--height", "14", "--quiet",
         "--exr", str(tmp_path / "single.exr"), "--out", str(tmp_path / "single.png"), *extra],
        check=True, stdout=subprocess.DEVNULL,
    )


def test_farm_equals_single_render_with_lost_failed_and_corrupt_chunks(tmp_path, scene4, penumbra_bin, monkeypatch):
    monkeypatch.setenv("PENUMBRA_FARM_CACHE", str(tmp_path / "cache"))
    o = opts(tmp_path, scene4, penumbra_bin, "--corrupt-once", "2", "--workdir", str(tmp_path / "work"))
    farm = Farm(o, log=lambda m: None)
    ray = FakeRay(fail_first={"0:1"})
    farm.run(ray)
    single(tmp_path, scene4, penumbra_bin)
    assert (tmp_path / "farm.exr").read_bytes() == (tmp_path / "single.exr").read_bytes()
    assert (tmp_path / "farm.png").read_bytes() == (tmp_path / "single.png").read_bytes()
    assert sorted(ray.calls) == ["0:0", "0:1", "0:1", "0:2", "0:2", "0:3"]
    assert farm.retries == 1 and farm.corrupt == 1
    assert ray.options["retry_exceptions"] == [worker.ChunkFailed, OSError] and ray.options["max_retries"] == 3


def test_frames_render_successive_shutters(tmp_path, scene4, penumbra_bin):
    o = opts(tmp_path, scene4, penumbra_bin, "--frames", "2", "--frame-shutter", "0.5", "--no-ship-scene")
    Farm(o, log=lambda m: None).run(FakeRay())
    for f, sh in [(0, "0.0..0.5"), (1, "0.5..1.0")]:
        single(tmp_path, scene4, penumbra_bin, "--shutter", sh)
        assert (tmp_path / f"farm_000{f}.exr").read_bytes() == (tmp_path / "single.exr").read_bytes()


def test_a_chunk_failing_every_time_stops_the_farm(tmp_path, scene4, penumbra_bin):
    o = opts(tmp_path, scene4, penumbra_bin, "--max-attempts", "2", "--sampler", "nonsense")
    with pytest.raises(FarmError, match="failed 2 times"):
        Farm(o, log=lambda m: None).run(FakeRay())


def test_worker_fail_once_hook(tmp_path, scene4, penumbra_bin):
    faults = {"marker_dir": str(tmp_path), "fail_once": ["0:0"]}
    job = {"key": "0:0", "a": 0, "b": 2, "args": ["--width", "8", "--height", "4"], "binary": penumbra_bin,
           "scene": str(scene4)}
    with pytest.raises(worker.ChunkFailed, match="fail-once"):
        worker.run_chunk(job, None, None, faults)
    r = worker.run_chunk(job, None, None, faults)
    assert r["data"][:4] == b"\x76\x2f\x31\x01"


def test_job_passes_render_settings(tmp_path, scene4, penumbra_bin):
    o = opts(tmp_path, scene4, penumbra_bin, "--cpus-per-task", "2", "--seed", "5", "--shutter", "0.25..0.5")
    farm = Farm(o, log=lambda m: None)
    fr = farm.frames[0]
    job = farm.job(fr, fr.chunks[1], "penumbra", "/s.toml")
    args = job["args"]
    assert args[args.index("--threads") + 1] == "2"
    assert args[args.index("--seed") + 1] == "5"
    assert args[args.index("--shutter") + 1] == "0.25..0.5"
    assert (job["a"], job["b"], job["key"]) == (fr.chunks[1].a, fr.chunks[1].b, "0:1")


def test_resume_renders_only_what_an_interrupted_run_left(tmp_path, scene4, penumbra_bin):
    work = str(tmp_path / "work")
    # First run: chunk 3 keeps failing, the farm gives up; chunks 0..2 are verified and kept
    # (with --merge-batch 2, some of them already in the running merge).
    o = opts(tmp_path, scene4, penumbra_bin, "--workdir", work, "--max-attempts", "1")
    farm = Farm(o, log=lambda m: None)
    with pytest.raises(FarmError):
        farm.run(FakeRay(fail_first={"0:3"}))
    assert not (tmp_path / "farm.exr").exists()
    # Chunk boundaries that do not line up with the running merge (samples 0..5) are refused.
    o = opts(tmp_path, scene4, penumbra_bin, "--workdir", work, "--resume", "--chunks", "3")
    with pytest.raises(FarmError, match="line up"):
        Farm(o, log=lambda m: None).run(FakeRay())
    o = opts(tmp_path, scene4, penumbra_bin, "--workdir", work, "--resume")
    ray = FakeRay()
    Farm(o, log=lambda m: None).run(ray)
    assert ray.calls == ["0:3"]
    single(tmp_path, scene4, penumbra_bin)
    assert (tmp_path / "farm.exr").read_bytes() == (tmp_path / "single.exr").read_bytes()


def hung_renders() -> list[str]:
    """Processes of the --hang-once hook still alive."""
    found = []
    for pid in os.listdir("/proc"):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
        except OSError:
            continue
        if b"time.sleep(86400)" in cmd:
            found.append(pid)
    return found


def test_a_hung_render_is_killed_at_the_chunk_timeout_and_retried(tmp_path, scene4, penumbra_bin):
    logs = []
    o = opts(tmp_path, scene4, penumbra_bin, "--hang-once", "1", "--chunk-timeout", "2")
    farm = Farm(o, log=logs.append)
    ray = FakeRay()
    farm.run(ray)
    single(tmp_path, scene4, penumbra_bin)
    assert (tmp_path / "farm.exr").read_bytes() == (tmp_path / "single.exr").read_bytes()
    assert sorted(ray.calls) == ["0:0", "0:1", "0:1", "0:2", "0:3"]
    assert any("chunk 1" in m and "timed out after 2 s" in m and "resubmitting" in m for m in logs), logs
    assert hung_renders() == [], "the hung render process was not killed"


def test_a_full_disk_fails_cleanly_and_the_chunk_moves_to_another_node(tmp_path, scene4, penumbra_bin, monkeypatch):
    # The worker's chunk folders go here, to show the failed attempt leaves nothing behind.
    wtmp = tmp_path / "worker-tmp"
    wtmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(wtmp))
    logs = []
    here = socket.gethostname()  # the node id a worker outside Ray reports
    o = opts(tmp_path, scene4, penumbra_bin, "--disk-full-once", "2")
    farm = Farm(o, log=logs.append)
    ray = FakeRay(nodes=[here, "node-b"])
    farm.run(ray)
    single(tmp_path, scene4, penumbra_bin)
    assert (tmp_path / "farm.exr").read_bytes() == (tmp_path / "single.exr").read_bytes()
    assert any(f"disk full on node {here}; resubmitting to another node" in m for m in logs), logs
    moved = [kw["scheduling_strategy"] for kw in ray.option_calls if isinstance(kw.get("scheduling_strategy"), Affinity)]
    assert [(s.node_id, s.soft) for s in moved] == [("node-b", True)]
    assert list(wtmp.iterdir()) == [], "the failed attempt left files behind"


def test_worker_disk_full_is_not_a_ray_retry(tmp_path, scene4, penumbra_bin):
    faults = {"marker_dir": str(tmp_path), "disk_full_once": ["0:0"]}
    job = {"key": "0:0", "a": 0, "b": 2, "args": ["--width", "8", "--height", "4"], "binary": penumbra_bin,
           "scene": str(scene4), "timeout": 60}
    with pytest.raises(worker.DiskFull, match=r"\[disk full on node .+\]: .*File too large"):
        worker.run_chunk(job, None, None, faults)
    assert not issubclass(worker.DiskFull, worker.ChunkFailed)
    assert worker.run_chunk(job, None, None, faults)["data"][:4] == b"\x76\x2f\x31\x01"


def test_watchdog_fires_after_its_time_and_not_once_done():
    fired = threading.Event()
    with worker.Watchdog(0.05, expire=fired.set):
        assert fired.wait(30), "the watchdog did not fire"
    quiet = threading.Event()
    w = worker.Watchdog(60, expire=quiet.set)
    with w:
        pass
    w.timer.join(30)
    assert not w.timer.is_alive() and not quiet.is_set()


def adaptive_opts(tmp_path, scene, binary, *extra):
    return cli.parser().parse_args(
        [str(scene), "--noise", "0.03", "--spp", "256", "--chunks", "3", "--width", "40", "--height", "24",
         "--binary", binary, "--exr", str(tmp_path / "farm.exr"), "--out", str(tmp_path / "farm.png"),
         "--workdir", str(tmp_path / "work"), *extra]
    )


def single_adaptive(tmp_path, scene, binary):
    subprocess.run(
        [binary, "render", str(scene), "--noise", "0.03", "--spp", "256", "--width", "40", "--height", "24",
         "--quiet", "--exr", str(tmp_path / "single.exr"), "--out", str(tmp_path / "single.png")],
        check=True, stdout=subprocess.DEVNULL,
    )


def test_adaptive_farm_equals_render_noise_with_lost_failed_and_corrupt_chunks(tmp_path, scene4, penumbra_bin):
    logs = []
    o = adaptive_opts(tmp_path, scene4, penumbra_bin, "--fail-once", "2:1", "--corrupt-once", "3:0")
    farm = Farm(o, log=logs.append)
    ray = FakeRay(fail_first={"1:2"})
    farm.run(ray)
    single_adaptive(tmp_path, scene4, penumbra_bin)
    assert (tmp_path / "farm.exr").read_bytes() == (tmp_path / "single.exr").read_bytes()
    assert (tmp_path / "farm.png").read_bytes() == (tmp_path / "single.png").read_bytes()
    rounds = sorted({int(k.split(":")[0]) for k in ray.calls})
    assert rounds == list(range(1, rounds[-1] + 1)) and rounds[-1] >= 3, ray.calls
    assert ray.calls.count("1:2") == 2 and ray.calls.count("2:1") == 2 and ray.calls.count("3:0") == 2, ray.calls
    assert farm.retries == 2 and farm.corrupt == 1
    assert any("adaptive render finished after round" in m and "reached the target" in m for m in logs), logs


def test_adaptive_farm_resumes_from_the_last_state(tmp_path, scene4, penumbra_bin):
    # A first run whose round 3 keeps failing stops with the state of round 2 in the workdir.
    o = adaptive_opts(tmp_path, scene4, penumbra_bin, "--max-attempts", "1")
    with pytest.raises(FarmError, match="round 3 chunk 0 failed"):
        Farm(o, log=lambda m: None).run(FakeRay(fail_first={"3:0"}))
    assert (tmp_path / "work" / "adaptive_state.exr").exists()
    ray = FakeRay()
    Farm(adaptive_opts(tmp_path, scene4, penumbra_bin, "--resume"), log=lambda m: None).run(ray)
    assert min(int(k.split(":")[0]) for k in ray.calls) == 3, ray.calls
    single_adaptive(tmp_path, scene4, penumbra_bin)
    assert (tmp_path / "farm.exr").read_bytes() == (tmp_path / "single.exr").read_bytes()


def test_adaptive_options_are_checked():
    for argv, what in [(["--frames", "2", "--frame-shutter", "0.5"], "--frames"), (["--noise", "0"], "positive")]:
        args = ["s.toml", "--exr", "x.exr", *argv] + ([] if "--noise" in argv else ["--noise", "0.01"])
        with pytest.raises(FarmError, match=what):
            Farm(cli.parser().parse_args(args + ["--binary", "/bin/true"]), log=lambda m: None)
    with pytest.raises(FarmError, match="--spp N"):
        Farm(cli.parser().parse_args(["s.toml", "--exr", "x.exr", "--binary", "/bin/true"]), log=lambda m: None)
