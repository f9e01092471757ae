"""Shared fixtures: paths to the shipped scenes and the shared reference data."""
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "data" / "scenes"
# The thesis's TWIN stellar model lives outside the repository (never committed).
# HYBRID_REFERENCE points elsewhere (a clone outside the project tree).
REFERENCE = Path(os.environ.get("HYBRID_REFERENCE", ROOT.parent / "shared" / "reference"))
TWIN_PROFILE = REFERENCE / "m_8_t_5.7.last1.muse_s2mm"


@pytest.fixture
def scenes_dir() -> Path:
    return SCENES


@pytest.fixture
def twin_profile() -> Path:
    if not TWIN_PROFILE.is_file():
        pytest.skip(f"TWIN reference profile not found at {TWIN_PROFILE} (shared/reference)")
    return TWIN_PROFILE
