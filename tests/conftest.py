"""Where the models come from: ../shared/data when it is there (CI requires it: STOKES_REQUIRE_DATA=1), else
the stand-ins the project makes itself (tests/standin.py, same layout), so a user's clone runs the tests
too. STOKES_STANDIN=1 uses the stand-ins even where the data is (to see what a user's clone runs). Checks of
the shipped models' own figures ask for ``shipped`` instead, which skips with its reason on a clone.

The one place the tests' import path is set: tests/ (standin, blender/helpers) and scripts/ (the scripts'
shared harness, build_extension), so every test imports them by name, however pytest was started."""
import os
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent
sys.path[:0] = [str(TESTS), str(TESTS.parent / "scripts")]
DATA = TESTS.parent.parent / "shared" / "data"
# tests/platforms check the other platforms' builds (scripts/release.sh, scripts/test_windows.sh set this):
# they need the cross-built wheels or the Windows interpreter, which the README's test command never builds.
collect_ignore = [] if os.environ.get("STOKES_PLATFORM_TESTS") == "1" else ["platforms"]


def _real() -> bool:
    return (DATA / "MANIFEST.json").exists() and os.environ.get("STOKES_STANDIN") != "1"


@pytest.fixture(scope="session")
def shipped():
    """../shared/data itself: for checks of the shipped models' own figures (a skip on a user's clone)."""
    if _real():
        return DATA
    if os.environ.get("STOKES_REQUIRE_DATA") == "1":
        pytest.fail(f"../shared/data is required in CI but missing at {DATA}")
    pytest.skip(f"../shared/data not found at {DATA}: this checks the shipped models' own figures")


@pytest.fixture(scope="session")
def data(tmp_path_factory):
    """A folder of models (mesh.obj, cage.obj, cage_deformed_NN.obj each): ../shared/data, or the stand-ins."""
    if _real():
        return DATA
    if os.environ.get("STOKES_REQUIRE_DATA") == "1" and os.environ.get("STOKES_STANDIN") != "1":
        pytest.fail(f"../shared/data is required in CI but missing at {DATA}")
    from standin import write_standins
    return write_standins(tmp_path_factory.getbasetemp() / "standin")


def pytest_report_header(config):
    return f"models: {DATA if _real() else 'stand-ins made by tests/standin.py (no ../shared/data)'}"
