"""Shared fixtures: the FMUs are built once per test session with build_fmu.py."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

KIP = 4448.2216  # N
# the paper's static forces per wheel line, kips: (suspension, tire) per axle
PAPER_STATICS = {
    "H20_44": [(3.704, 5.260), (13.440, 15.040)],
    "HS20_44": [(2.915, 3.995), (14.193, 15.994), (14.573, 16.012)],
}


# ---- another build of the FMUs (docs/reliability.md) -------------------------------------
# TRUCK_IMPACT_FMU_DIR=build/fmus-sanitize runs the FMU tests against the ASan/UBSan build
# (tests/test_sanitizers.py does, with the sanitizer runtime preloaded). The `fmus` fixture
# builds into that folder; the harness reads the same variable (harness.common.fmu_dir).
FMU_DIR = Path(os.environ.get("TRUCK_IMPACT_FMU_DIR") or ROOT / "build" / "fmus").resolve()
SANITIZE_BUILD = FMU_DIR.name == "fmus-sanitize"
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def fmus() -> dict[str, Path]:
    import build_fmu
    build_fmu.main(["--sanitize"] if SANITIZE_BUILD else [])
    out = {m: FMU_DIR / f"{m}.fmu" for m in build_fmu.discover()}
    for p in out.values():
        assert p.exists(), p
    return out
