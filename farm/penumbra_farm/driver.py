"""The driver: submits chunks as Ray tasks, verifies and merges partials as they arrive,
recomputes lost, failed and corrupt chunks, and writes the finished frames."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from . import plan
from .plan import Chunk


# The mark a worker puts in a disk-full error (worker.DiskFull), naming its node.
DISK_FULL = re.compile(r"\[disk full on node ([^\]\s]+)\]")


class FarmError(RuntimeError):
    """A render that cannot finish (printed as one error line)."""


@dataclass
class FrameState:
    index: int
    shutter: tuple[float, float] | None
    out: str | None
    exr: str | None
    chunks: list[Chunk]
    done: set = field(default_factory=set)
    pending: list = field(default_factory=list)  # verified partial files not yet merged
    merged: Path | None = None  # running merge of the chunks merged so far
    merged_samples: int = 0
    scene_hash: str | None = None
    last_merge: float = field(default_factory=time.monotonic)
    finished: bool = False

    @property
    def name(self) -> str:
        return f"frame {self.index}"


def run_tool(cmd: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


class Farm:
    """One farm run (all frames). `opts` is the parsed command line (see cli.py)."""

    def __init__(self, opts, log=None):
        self.o = opts
        self.log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
        self.binary = resolve_binary(opts.binary)
        self.workdir = Path(opts.workdir or tempfile.mkdtemp(prefix="penumbra-farm-"))
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.own_workdir = opts.workdir is None
        self.t0 = time.monotonic()
        self.retries = 0
        self.corrupt = 0
        shutters: list[tuple[float, float] | None]
        if opts.frames > 1 or opts.frame_shutter is not None:
            if opts.frame_shutter is None:
                raise FarmError("--frames needs --frame-shutter D (the length of each frame's shutter interval)")
            shutters = list(
                plan.frame_shutters(opts.frames, opts.frame_shutter, opts.frame_start, opts.frame_interval)
            )
        else:
            shutters = [plan.parse_shutter(opts.shutter) if opts.shutter else None]
        if opts.noise is not None:
            if len(shutters) > 1:
                raise FarmError("--noise renders one frame: it cannot be combined with --frames")
            if not (opts.noise > 0 and opts.noise < float("inf")):
                raise FarmError("--noise must be a positive number, e.g. 0.01")
            if opts.chunks < 1:
                raise FarmError("--chunks must be >= 1")
            ranges = []
        elif opts.spp is None:
            raise FarmError("give --spp N (samples per pixel) or --noise X (adaptive, to a target error)")
        else:
            ranges = plan.split_samples(opts.spp, opts.chunks)
        self.frames = [
            FrameState(
                index=f,
                shutter=sh,
                out=plan.frame_path(opts.out, f, len(shutters)),
                exr=plan.frame_path(opts.exr, f, len(shutters)),
                chunks=[Chunk(f, k, a, b) for k, (a, b) in enumerate(ranges)],
            )
            for f, sh in enumerate(shutters)
        ]
        self.total = sum(len(fr.chunks) for fr in self.frames)
        if opts.resume and opts.workdir is None:
            raise FarmError("--resume needs the --workdir of the interrupted run")

    def resume(self) -> None:
        """Takes up the verified partials an interrupted run left in --workdir: a frame's running
        merge and single chunks. Only the chunks they do not hold are rendered."""
        reused = 0
        for fr in self.frames:
            merged = self.workdir / f"f{fr.index:04d}_merged.exr"
            if merged.exists():
                info = self.verify(merged)
                if not info.get("ok"):
                    raise FarmError(f"{merged}: {info.get('error')}; remove it or use another --workdir")
                have = plan.parse_sample_set(info["samples"])
                for ch in fr.chunks:
                    inside = any(a <= ch.a and ch.b <= b for a, b in have)
                    touches = any(a < ch.b and ch.a < b for a, b in have)
                    if inside:
                        fr.done.add(ch.index)
                    elif touches:
                        raise FarmError(
                            f"{merged} holds samples {info['samples']}, which do not line up with the "
                            f"chunks of --spp {self.o.spp} --chunks {self.o.chunks}; use the same options or another --workdir"
                        )
                fr.merged, fr.scene_hash = merged, info.get("scene_hash")
                reused += len(fr.done)
            for ch in fr.chunks:
                path = self.workdir / f"f{fr.index:04d}_c{ch.index:04d}_{ch.a}-{ch.b}.exr"
                if ch.index in fr.done or not path.exists():
                    continue
                info = self.verify(path)
                if info.get("ok") and info.get("samples") == ch.samples and (
                    fr.scene_hash is None or info.get("scene_hash") == fr.scene_hash
                ):
                    fr.scene_hash = fr.scene_hash or info.get("scene_hash")
                    fr.pending.append(path)
                    fr.done.add(ch.index)
                    reused += 1
                else:
                    path.unlink()
        self.log(f"resuming from {self.workdir}: {reused} of {self.total} chunks already rendered")

    # ---- tools -------------------------------------------------------------------------

    def verify(self, path: Path) -> dict:
        """Runs `penumbra verify --json` on one partial."""
        r = run_tool([self.binary, "verify", "--json", str(path)])
        try:
            info = json.loads(r.stdout.strip().splitlines()[0])
        except (IndexError, ValueError):
            return {"ok": False, "error": (r.stderr or r.stdout).strip() or f"penumbra verify exited {r.returncode}"}
        if r.returncode != 0:
            info["ok"] = False
        return info

    def merge(self, inputs: list[Path], partial: Path | None = None, out=None, exr=None) -> None:
        cmd = [self.binary, "merge", *map(str, inputs), "--quiet"]
        if partial is not None:
            cmd += ["--partial", str(partial)]
        if out:
            cmd += ["--out", out, "--exposure", str(self.o.exposure), "--tonemap", self.o.tonemap]
        if exr:
            cmd += ["--exr", exr]
        r = run_tool(cmd)
        if r.returncode != 0:
            raise FarmError(f"penumbra merge failed: {r.stderr.strip()}")

    # ---- chunk results -----------------------------------------------------------------

    def accept(self, fr: FrameState, ch: Chunk, result: dict) -> bool:
        """Stores and verifies a returned partial; False if it must be recomputed."""
        path = self.workdir / f"f{fr.index:04d}_c{ch.index:04d}_{ch.a}-{ch.b}.exr"
        tmp = path.with_suffix(".tmp")
        try:
            tmp.write_bytes(result["data"])
        except OSError as e:
            tmp.unlink(missing_ok=True)
            raise FarmError(f"cannot store the partial of {fr.name} chunk {ch.index} in {self.workdir}: {e}") from None
        info = self.verify(tmp)
        problem = None
        if not info.get("ok"):
            problem = info.get("error", "invalid partial")
        elif info.get("samples") != ch.samples:
            problem = f"holds samples {info.get('samples')}, expected {ch.samples}"
        elif fr.scene_hash is not None and info.get("scene_hash") != fr.scene_hash:
            problem = f"scene hash {info.get('scene_hash')} differs from the frame's {fr.scene_hash}"
        if problem:
            tmp.unlink(missing_ok=True)
            self.corrupt += 1
            self.log(
                f"corrupt partial: {fr.name} chunk {ch.index} (samples {ch.samples}) from {result.get('node')}: "
                f"{problem}; recomputing"
            )
            return False
        fr.scene_hash = fr.scene_hash or info.get("scene_hash")
        os.replace(tmp, path)
        fr.pending.append(path)
        fr.done.add(ch.index)
        return True

    def maybe_merge(self, fr: FrameState, force: bool = False) -> None:
        """Folds verified partials into the frame's running merge: in batches, so the driver
        keeps one partial per frame on disk while a long render goes on."""
        if not fr.pending:
            return
        due = len(fr.pending) >= self.o.merge_batch or time.monotonic() - fr.last_merge >= self.o.merge_interval
        if not (force or due):
            return
        inputs = ([fr.merged] if fr.merged else []) + fr.pending
        target = self.workdir / f"f{fr.index:04d}_merged.exr"
        tmp = self.workdir / f"f{fr.index:04d}_merged.tmp.exr"
        self.merge(inputs, partial=tmp)
        os.replace(tmp, target)
        if not self.o.keep_partials:
            for p in fr.pending:
                p.unlink(missing_ok=True)
        fr.merged = target
        fr.merged_samples = sum(self._chunk(fr, k).b - self._chunk(fr, k).a for k in fr.done)
        fr.pending = []
        fr.last_merge = time.monotonic()

    @staticmethod
    def _chunk(fr: FrameState, k: int) -> Chunk:
        return fr.chunks[k]

    def finish(self, fr: FrameState) -> None:
        inputs = ([fr.merged] if fr.merged else []) + fr.pending
        outs = [x for x in (fr.out, fr.exr) if x]
        for x in outs:
            Path(x).parent.mkdir(parents=True, exist_ok=True)
        self.merge(inputs, out=fr.out, exr=fr.exr)
        fr.finished = True
        if not self.o.keep_partials:
            for p in inputs:
                p.unlink(missing_ok=True)
        self.log(f"{fr.name} done: {', '.join(outs)} ({self.o.spp} spp)")

    # ---- the run -----------------------------------------------------------------------

    def job(self, fr: FrameState, ch: Chunk, worker_binary: str, scene_path: str) -> dict:
        threads = self.o.threads_per_task or max(1, int(self.o.cpus_per_task))
        args = plan.render_args(self.o) + ["--threads", str(threads)]
        if fr.shutter is not None:
            args += ["--shutter", f"{plan.format_float(fr.shutter[0])}..{plan.format_float(fr.shutter[1])}"]
        timeout = self.o.chunk_timeout if self.o.chunk_timeout and self.o.chunk_timeout > 0 else None
        return {
            "key": ch.key,
            "a": ch.a,
            "b": ch.b,
            "args": args,
            "binary": worker_binary,
            "scene": scene_path,
            "timeout": timeout,
        }

    def cluster(self, ray) -> "Cluster":
        """What every task of the run shares: the shipped scene and binary, the fault hooks and
        the Ray options."""
        from .worker import ChunkFailed, run_chunk

        o = self.o
        scene_ref = ray.put(plan.scene_bundle(o.scene)) if o.ship_scene else None
        binary_ref = ray.put(plan.binary_bundle(self.binary)) if o.ship_binary else None
        faults = None
        if any(getattr(o, k, None) for k in plan.FAULT_KINDS):
            marker_dir = Path(o.fault_dir or (self.workdir / "faults"))
            marker_dir.mkdir(parents=True, exist_ok=True)
            faults = plan.Faults(
                str(marker_dir.resolve()),
                **{k: [plan.normalise_chunk_key(c) for c in getattr(o, k, [])] for k in plan.FAULT_KINDS},
            ).to_dict()
        # Ray retries a failed render (ChunkFailed: an error exit, a timeout) and a lost worker
        # itself; a full disk (worker.DiskFull) is not retried there but resubmitted below to
        # another node.
        options = {"num_cpus": o.cpus_per_task, "max_retries": o.max_retries, "retry_exceptions": [ChunkFailed, OSError]}
        if o.spread:
            options["scheduling_strategy"] = "SPREAD"
        remote = ray.remote(run_chunk)
        return Cluster(
            ray, remote, options, scene_ref, binary_ref, faults, o.worker_binary or self.binary, str(Path(o.scene).resolve())
        )

    def run(self, ray) -> None:
        """Renders every frame on the connected Ray cluster."""
        if self.o.noise is not None:
            return self.run_adaptive(ray)
        o = self.o
        c = self.cluster(ray)
        pending: dict = {}

        def submit(fr: FrameState, ch: Chunk) -> None:
            ch.attempts += 1
            pending[c.submit(self.job(fr, ch, c.worker_binary, c.scene_path), ch.attempts)] = (fr, ch)

        if o.resume:
            self.resume()
        for fr in self.frames:
            if len(fr.done) == len(fr.chunks) and not fr.finished:
                self.finish(fr)
            for ch in fr.chunks:
                if ch.index not in fr.done:
                    submit(fr, ch)
        if not pending:
            self.log("nothing left to render")
            return
        self.log(
            f"submitted {self.total} chunks ({len(self.frames)} frame(s) x {len(self.frames[0].chunks)} chunks, "
            f"{o.spp} spp) to a cluster of {int(ray.cluster_resources().get('CPU', 0))} CPUs"
        )
        finished = 0
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
            for ref in ready:
                fr, ch = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayError as e:  # failed after Ray's own retries, or lost
                    first = str(e).strip().splitlines()
                    why = first[-1] if first else type(e).__name__
                    if ch.attempts >= o.max_attempts:
                        raise FarmError(
                            f"{fr.name} chunk {ch.index} (samples {ch.samples}) failed {ch.attempts} times; "
                            f"last error: {why}"
                        ) from None
                    self.retries += 1
                    self.log(f"{fr.name} chunk {ch.index} {c.failed(e, why)}")
                    submit(fr, ch)
                    continue
                if not self.accept(fr, ch, result):
                    if ch.attempts >= o.max_attempts:
                        raise FarmError(f"{fr.name} chunk {ch.index} returned a corrupt partial {ch.attempts} times")
                    submit(fr, ch)
                    continue
                finished += 1
                el = time.monotonic() - self.t0
                eta = el / finished * (self.total - finished)
                self.log(
                    f"[{finished:>{len(str(self.total))}}/{self.total}] {fr.name} chunk {ch.index} samples {ch.samples} "
                    f"from {result.get('node')} in {result.get('seconds', 0):.2f} s"
                    f" | elapsed {el:.1f} s, eta {eta:.1f} s, retries {self.retries}, corrupt {self.corrupt}"
                )
                if len(fr.done) == len(fr.chunks):
                    self.finish(fr)
                else:
                    self.maybe_merge(fr)
        self.log(
            f"farm finished {len(self.frames)} frame(s), {self.total} chunks in {time.monotonic() - self.t0:.1f} s "
            f"({self.retries} resubmitted after failures, {self.corrupt} corrupt partials recomputed)"
        )

    # ---- adaptive mode ---------------------------------------------------------------------

    def state_info(self, path: Path) -> dict:
        """`penumbra verify --json` of a state partial, which must be a whole adaptive state."""
        info = self.verify(path)
        if not info.get("ok") or not info.get("state"):
            raise FarmError(f"{path} is not the state of an adaptive render: {info.get('error', 'not a whole state')}")
        return info

    def adaptive_job(self, rnd: int, k: int, n: int, c: "Cluster") -> dict:
        threads = self.o.threads_per_task or max(1, int(self.o.cpus_per_task))
        args = plan.render_args(self.o) + ["--noise", plan.format_float(self.o.noise), "--threads", str(threads)]
        if self.o.spp is not None:
            args += ["--spp", str(self.o.spp)]
        timeout = self.o.chunk_timeout if self.o.chunk_timeout and self.o.chunk_timeout > 0 else None
        return {"key": f"{rnd}:{k}", "tiles": f"{k}/{n}", "args": args, "binary": c.worker_binary,
                "scene": c.scene_path, "timeout": timeout}

    def run_adaptive(self, ray) -> None:
        """Adaptive mode (`--noise`): round after round, the round's tiles are split into
        --chunks shares (`penumbra render --tiles K/N --resume STATE`), each a Ray task; the
        verified parts are merged with the state they continue into the next state, until
        `penumbra verify` says the render is finished. The image is bit-identical to
        `penumbra render --noise X` in one process."""
        o = self.o
        c = self.cluster(ray)
        state_path = self.workdir / "adaptive_state.exr"
        state: Path | None = None
        if o.resume and state_path.exists():
            info = self.state_info(state_path)
            state = state_path
            self.log(f"resuming from {state_path}: round {info['round']} rendered")
        n = o.chunks
        while True:
            rnd = 1
            if state is not None:
                info = self.state_info(state)
                if info.get("finished"):
                    break
                rnd = info["round"] + 1
            state_ref = ray.put(state.read_bytes()) if state is not None else None
            t_round = time.monotonic()
            attempts = [0] * n
            pending: dict = {}
            parts: dict[int, Path] = {}

            def submit(k: int) -> None:
                attempts[k] += 1
                ref = c.submit(self.adaptive_job(rnd, k, n, c), attempts[k], state_ref)
                pending[ref] = k

            for k in range(n):
                submit(k)
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=1.0)
                for ref in ready:
                    k = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except ray.exceptions.RayError as e:
                        first = str(e).strip().splitlines()
                        why = first[-1] if first else type(e).__name__
                        if attempts[k] >= o.max_attempts:
                            raise FarmError(f"round {rnd} chunk {k} failed {attempts[k]} times; last error: {why}") from None
                        self.retries += 1
                        self.log(f"round {rnd} chunk {k} {c.failed(e, why)}")
                        submit(k)
                        continue
                    path = self.accept_part(rnd, k, result)
                    if path is None:
                        if attempts[k] >= o.max_attempts:
                            raise FarmError(f"round {rnd} chunk {k} returned a corrupt partial {attempts[k]} times")
                        submit(k)
                        continue
                    parts[k] = path
            inputs = ([state] if state is not None else []) + [parts[k] for k in range(n)]
            tmp = self.workdir / "adaptive_state.tmp.exr"
            self.merge(inputs, partial=tmp)
            os.replace(tmp, state_path)
            state = state_path
            if not o.keep_partials:
                for p in parts.values():
                    p.unlink(missing_ok=True)
            info = self.state_info(state)
            if info["round"] != rnd:
                raise FarmError(f"the merged state is of round {info['round']}, expected {rnd}")
            err = info.get("rel_error")
            self.log(
                f"round {rnd}: {n} chunks in {time.monotonic() - t_round:.2f} s, {info['spp']} spp on average"
                + (f", estimated relative error {err:.5f}" if err is not None else "")
                + f" | elapsed {time.monotonic() - self.t0:.1f} s, retries {self.retries}, corrupt {self.corrupt}"
            )
        fr = self.frames[0]
        for x in (fr.out, fr.exr):
            if x:
                Path(x).parent.mkdir(parents=True, exist_ok=True)
        self.merge([state], out=fr.out, exr=fr.exr)
        if not o.keep_partials:
            state.unlink(missing_ok=True)
        outs = ", ".join(x for x in (fr.out, fr.exr) if x)
        why = {"target": "reached the target", "max_spp": "every pixel that needs more has --spp"}.get(info["finished"])
        err = info.get("rel_error")
        self.log(
            f"adaptive render finished after round {info['round']} ({why or info['finished']}; estimated relative error "
            f"{'unknown' if err is None else f'{err:.5f}'}, {info['spp']} spp on average): {outs} in "
            f"{time.monotonic() - self.t0:.1f} s "
            f"({self.retries} resubmitted after failures, {self.corrupt} corrupt partials recomputed)"
        )

    def accept_part(self, rnd: int, k: int, result: dict) -> Path | None:
        """Stores and verifies chunk `k` of adaptive round `rnd`; None if it must be recomputed."""
        path = self.workdir / f"round{rnd:04d}_c{k:04d}.exr"
        tmp = path.with_suffix(".tmp")
        try:
            tmp.write_bytes(result["data"])
        except OSError as e:
            tmp.unlink(missing_ok=True)
            raise FarmError(f"cannot store the partial of round {rnd} chunk {k} in {self.workdir}: {e}") from None
        info = self.verify(tmp)
        problem = None
        if not info.get("ok"):
            problem = info.get("error", "invalid partial")
        elif info.get("round") != rnd:
            problem = f"holds round {info.get('round')}, expected {rnd}"
        if problem:
            tmp.unlink(missing_ok=True)
            self.corrupt += 1
            self.log(f"corrupt partial: round {rnd} chunk {k} from {result.get('node')}: {problem}; recomputing")
            return None
        os.replace(tmp, path)
        return path

    @staticmethod
    def elsewhere(ray, avoid: set[str], attempt: int):
        """A scheduling strategy for an alive node with CPUs that is not in `avoid` (nodes whose
        disk was full), taking turns by attempt; None if there is no such node. Soft: if that
        node dies, Ray places the task anywhere."""
        try:
            nodes = [
                n["NodeID"]
                for n in ray.nodes()
                if n.get("Alive") and n.get("Resources", {}).get("CPU", 0) > 0 and n["NodeID"] not in avoid
            ]
        except Exception:  # noqa: BLE001 - no node list (an old Ray, Ray Client): let Ray choose
            return None
        if not nodes:
            return None
        strategies = getattr(getattr(ray, "util", None), "scheduling_strategies", None)
        if strategies is None:
            import ray.util.scheduling_strategies as strategies
        return strategies.NodeAffinitySchedulingStrategy(node_id=nodes[attempt % len(nodes)], soft=True)

    def cleanup(self, ok: bool) -> None:
        if ok and self.own_workdir and not self.o.keep_partials:
            shutil.rmtree(self.workdir, ignore_errors=True)
        elif not ok:
            self.log(f"partials kept in {self.workdir}")


class Cluster:
    """Submits tasks with what a run shares, and moves a task off nodes whose disk was full."""

    def __init__(self, ray, remote, options, scene_ref, binary_ref, faults, worker_binary, scene_path):
        self.ray, self.remote, self.options = ray, remote, options
        self.task = remote.options(**options)
        self.scene_ref, self.binary_ref, self.faults = scene_ref, binary_ref, faults
        self.worker_binary, self.scene_path = worker_binary, scene_path
        self.full_nodes: set[str] = set()

    def submit(self, job: dict, attempt: int, *extra):
        """A task for `job` (its `attempt`-th), placed away from full disks; returns its ref."""
        t = self.task
        elsewhere = Farm.elsewhere(self.ray, self.full_nodes, attempt) if self.full_nodes else None
        if elsewhere is not None:
            t = self.remote.options(**{**self.options, "scheduling_strategy": elsewhere})
        return t.remote(job, self.scene_ref, self.binary_ref, self.faults, *extra)

    def failed(self, e: Exception, why: str) -> str:
        """What to log of a failed task (and the node to avoid, on a full disk)."""
        full = DISK_FULL.search(str(e))
        if full:
            self.full_nodes.add(full.group(1))
            return f"disk full on node {full.group(1)}; resubmitting to another node"
        return f"failed ({type(e).__name__}: {why}); resubmitting"


def resolve_binary(binary: str | None) -> str:
    """The penumbra binary the driver runs (verify, merge)."""
    cand = binary or os.environ.get("PENUMBRA_BIN") or "penumbra"
    found = shutil.which(cand) if os.sep not in cand else (cand if os.access(cand, os.X_OK) else None)
    if not found:
        raise FarmError(
            f"penumbra binary `{cand}` not found: build it (cargo build --release) and pass "
            "--binary target/release/penumbra, or put `penumbra` on PATH"
        )
    return str(Path(found).resolve())
