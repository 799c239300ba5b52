"""The weights are bitwise those of the commit before issue 40's refactor (9737e5e): scripts/check_weights.py
recorded the SHA-256 of every array of every bind choice on the shipped models with that commit's module
(tests/fixtures/weights_9737e5e.json; binds are bitwise deterministic there, in one process, across
processes and across thread counts). This checks a cheap subset, in seconds: every case on the sphere but
the Jacobi solver (which fails there, after 20 s or more, with the error recorded), and the Jacobi solver on
the arm. The whole check: `.venv/bin/python scripts/check_weights.py --check tests/fixtures/weights_9737e5e.json`
(about 2 minutes on 2 cores)."""
import json
from pathlib import Path

import check_weights

REFERENCE = Path(__file__).resolve().parent / "fixtures" / "weights_9737e5e.json"


def test_the_weights_are_bitwise_the_last_releases(shipped):
    reference = json.loads(REFERENCE.read_text())["cases"]
    sphere = [c for c in check_weights.ALL_CASES if c != "stokes-jacobi"]
    got, bad = check_weights.run(["sphere"], sphere, reference)
    more, bad_arm = check_weights.run(["arm"], ["stokes-jacobi"], reference)
    got |= more
    assert len(got) == len(sphere) + 1 and all(k in reference for k in got)
    # Not a test that cannot fail: the sphere's cases include a refused bind and real arrays alike.
    assert any("error" in v for v in got.values()) and any("weights" in v for v in got.values())
    assert not bad + bad_arm, {k: (got[k], reference[k]) for k in bad + bad_arm}
