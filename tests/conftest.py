import os
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data"


@pytest.fixture(scope="session")
def data():
    """../shared/data, or a skip with the reason; CI (STOKES_REQUIRE_DATA=1) fails instead."""
    if (DATA / "MANIFEST.json").exists():
        return DATA
    if os.environ.get("STOKES_REQUIRE_DATA") == "1":
        pytest.fail(f"../shared/data is required in CI but missing at {DATA}")
    pytest.skip(f"../shared/data not found at {DATA}: data-dependent test skipped")
