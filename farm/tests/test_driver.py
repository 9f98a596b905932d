"""The driver against the real penumbra binary, with an in-process stand-in for Ray (tasks run
at submission; failures surface at get, as Ray's do after its own retries)."""

import subprocess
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


class FakeRay:
    exceptions = types.SimpleNamespace(RayError=FakeRayError)

    def __init__(self, fail_first=()):
        self.fail_first = set(fail_first)  # chunk keys whose first submission is lost
        self.calls = []

    def put(self, x):
        return x

    def cluster_resources(self):
        return {"CPU": 1}

    def remote(self, fn):
        ray = self

        class Task:
            def options(self, **kw):
                ray.options = kw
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
    assert ray.options["retry_exceptions"] is True and ray.options["max_retries"] == 3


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
