"""Pure planning logic (no Ray): chunks, frames, output names, scene bundles, fault hooks."""

from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - older Pythons
    tomllib = None  # type: ignore[assignment]


def split_samples(spp: int, chunks: int) -> list[tuple[int, int]]:
    """Splits sample indices [0, spp) into at most `chunks` contiguous, nearly equal ranges."""
    if spp < 1:
        raise ValueError("--spp must be >= 1")
    if chunks < 1:
        raise ValueError("--chunks must be >= 1")
    chunks = min(chunks, spp)
    base, extra = divmod(spp, chunks)
    out, a = [], 0
    for k in range(chunks):
        b = a + base + (1 if k < extra else 0)
        out.append((a, b))
        a = b
    return out


def parse_sample_set(text: str) -> list[tuple[int, int]]:
    """Parses `A..B[,C..D...]` as written in partial headers."""
    out = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        a, sep, b = part.partition("..")
        if not sep:
            raise ValueError(f"`{text}` is not a sample set")
        out.append((int(a), int(b)))
    return out


def format_float(x: float) -> str:
    """A decimal that round-trips (Python's repr), as `penumbra render --shutter` expects."""
    return repr(float(x))


def frame_shutters(
    frames: int, shutter: float, start: float = 0.0, interval: float | None = None
) -> list[tuple[float, float]]:
    """Shutter intervals of `frames` successive frames: frame f is open over
    [start + f*interval, start + f*interval + shutter] (interval defaults to the shutter)."""
    if frames < 1:
        raise ValueError("--frames must be >= 1")
    if not shutter > 0:
        raise ValueError("--frame-shutter must be > 0")
    step = shutter if interval is None else interval
    if not step > 0:
        raise ValueError("--frame-interval must be > 0")
    return [(start + f * step, start + f * step + shutter) for f in range(frames)]


def parse_shutter(text: str) -> tuple[float, float]:
    """Parses OPEN..CLOSE."""
    m = re.fullmatch(r"\s*([-+0-9.eE]+)\s*\.\.\s*([-+0-9.eE]+)\s*", text)
    if not m:
        raise ValueError(f"`{text}` is not a shutter interval OPEN..CLOSE")
    a, b = float(m.group(1)), float(m.group(2))
    if b < a:
        raise ValueError(f"`{text}`: need OPEN <= CLOSE")
    return a, b


def frame_path(path: str | None, frame: int, frames: int) -> str | None:
    """Output name of a frame: `{frame...}` in the name is formatted with the frame number;
    otherwise `_NNNN` goes before the extension when there are several frames."""
    if path is None:
        return None
    if "{frame" in path:
        return path.format(frame=frame)
    if frames == 1:
        return path
    p = Path(path)
    return str(p.with_name(f"{p.stem}_{frame:04d}{p.suffix}"))


@dataclass
class Chunk:
    """One task: samples [a, b) of one frame."""

    frame: int
    index: int
    a: int
    b: int
    attempts: int = 0

    @property
    def key(self) -> str:
        """Stable name, `FRAME:INDEX`, used by the fault hooks."""
        return f"{self.frame}:{self.index}"

    @property
    def samples(self) -> str:
        return f"{self.a}..{self.b}"


def normalise_chunk_key(text: str) -> str:
    """`K` means chunk K of frame 0; `F:K` chunk K of frame F."""
    text = text.strip()
    if re.fullmatch(r"\d+", text):
        return f"0:{int(text)}"
    m = re.fullmatch(r"(\d+):(\d+)", text)
    if not m:
        raise ValueError(f"`{text}` is not a chunk (K or FRAME:K)")
    return f"{int(m.group(1))}:{int(m.group(2))}"


@dataclass
class Faults:
    """Test hooks: chunks that fail once (an exception), kill their worker process once, return
    a corrupted partial once, hang once (the render process never ends) or find the disk full
    once (the render cannot write its partial). "Once" is recorded by a marker file created
    atomically in `marker_dir`, which must be visible to every worker (a shared or local
    filesystem)."""

    marker_dir: str = ""
    fail_once: list[str] = field(default_factory=list)
    kill_once: list[str] = field(default_factory=list)
    corrupt_once: list[str] = field(default_factory=list)
    hang_once: list[str] = field(default_factory=list)
    disk_full_once: list[str] = field(default_factory=list)

    def any(self) -> bool:
        return any(getattr(self, k) for k in FAULT_KINDS)

    def to_dict(self) -> dict:
        return {"marker_dir": self.marker_dir, **{k: list(getattr(self, k)) for k in FAULT_KINDS}}


FAULT_KINDS = ("fail_once", "kill_once", "corrupt_once", "hang_once", "disk_full_once")


def take_fault(faults: dict | None, key: str) -> str | None:
    """The fault to inject into this attempt of chunk `key`, if any: the first attempt of a
    listed chunk creates the marker file and gets the fault; later attempts find it."""
    if not faults:
        return None
    for kind in FAULT_KINDS:
        if key in faults.get(kind, ()):
            marker = Path(faults["marker_dir"]) / f"{kind}-{key.replace(':', '_')}"
            try:
                fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                continue
            os.close(fd)
            return kind
    return None


def corrupt_bytes(data: bytes) -> bytes:
    """Flips one bit in the middle of the pixel data (what a bad disk or network would do)."""
    if not data:
        return b"\x00"
    b = bytearray(data)
    b[len(b) * 2 // 3] ^= 0x04
    return bytes(b)


def mesh_files(scene_text: str) -> list[str]:
    """Mesh files a scene references (`[[objects]] type = "mesh"`, `file = ...`)."""
    if tomllib is None:  # pragma: no cover
        return re.findall(r'^\s*file\s*=\s*"([^"]+)"', scene_text, re.M)
    doc = tomllib.loads(scene_text)
    return [o["file"] for o in doc.get("objects", []) if o.get("type") == "mesh" and "file" in o]


def scene_bundle(scene: str | os.PathLike) -> dict:
    """The scene file and the mesh files it references, as bytes, to ship to workers. The
    scene keeps its file name (it names the image when the scene has no `name`) and meshes
    keep their paths relative to it, so the scene hash and output are the same as for the
    original files."""
    path = Path(scene)
    text = path.read_text(encoding="utf-8")
    files = {path.name: path.read_bytes()}
    for rel in mesh_files(text):
        p = PurePosixPath(rel.replace("\\", "/"))
        if p.is_absolute() or ".." in p.parts:
            raise ValueError(
                f"{path}: mesh `{rel}` lies outside the scene's folder; it cannot be shipped to "
                "workers. Use --no-ship-scene with the scene on a filesystem every worker sees."
            )
        files[str(p)] = (path.parent / rel).read_bytes()
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + len(files[name]).to_bytes(8, "little") + files[name])
    return {"scene": path.name, "files": files, "digest": h.hexdigest()[:24]}


def materialize_scene(bundle: dict, cache: Path) -> Path:
    """Writes a shipped scene into `cache/scenes/DIGEST/` once per node; returns its path."""
    d = cache / "scenes" / bundle["digest"]
    target = d / bundle["scene"]
    if target.exists():
        return target
    for name, data in bundle["files"].items():
        _write_atomic(d / name, data)
    return target


def binary_bundle(binary: str | os.PathLike) -> dict:
    data = Path(binary).read_bytes()
    return {"bytes": data, "digest": hashlib.sha256(data).hexdigest()[:24]}


def materialize_binary(bundle: dict, cache: Path) -> Path:
    """Writes a shipped penumbra binary into `cache/bin/DIGEST/penumbra` once per node."""
    target = cache / "bin" / bundle["digest"] / "penumbra"
    if not target.exists():
        _write_atomic(target, bundle["bytes"], mode=0o755)
    return target


def _write_atomic(path: Path, data: bytes, mode: int = 0o644) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.chmod(tmp, mode)
    os.replace(tmp, path)


def render_args(opts) -> list[str]:
    """`penumbra render` options passed through from the farm command line."""
    out: list[str] = []
    for flag, value in (
        ("--width", opts.width),
        ("--height", opts.height),
        ("--seed", opts.seed),
        ("--sampler", opts.sampler),
        ("--integrator", opts.integrator),
        ("--max-depth", opts.max_depth),
    ):
        if value is not None:
            out += [flag, str(value)]
    return out
