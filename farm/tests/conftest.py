import os
import shutil
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def penumbra_bin() -> str:
    """The penumbra binary: $PENUMBRA_BIN, else the repo's release build."""
    cand = os.environ.get("PENUMBRA_BIN") or str(REPO / "target" / "release" / "penumbra")
    found = cand if os.access(cand, os.X_OK) else shutil.which(cand)
    assert found, f"penumbra binary not found at {cand}: run cargo build --release or set PENUMBRA_BIN"
    return found


@pytest.fixture(scope="session")
def scene4() -> Path:
    return REPO / "assets" / "scene4.toml"


@pytest.fixture(autouse=True)
def farm_cache(tmp_path, monkeypatch):
    """Shipped scenes and binaries are unpacked under the test's tmp_path."""
    monkeypatch.setenv("PENUMBRA_FARM_CACHE", str(tmp_path / "cache"))
