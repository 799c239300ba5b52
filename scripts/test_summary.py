"""The closing summary of scripts/test.sh: every test that did not run, and why, from the logs of cargo and
pytest, then the totals as one line.

    python scripts/test_summary.py LABEL=LOG [LABEL=LOG ...]

A cargo log is read for `test NAME ... ignored, REASON` under its `Running tests/FILE.rs` header and for
its `test result:` lines; a pytest log (run with -rs) for its `SKIPPED [n] FILE:LINE: REASON` lines and its
closing counts. Exits 1 if a log shows a failure that its runner's exit status did not already stop on.
"""
import re
import sys
from pathlib import Path

CARGO_RESULT = re.compile(r"test result: \w+\. (\d+) passed; (\d+) failed; (\d+) ignored")
CARGO_IGNORED = re.compile(r"^test (.+?) \.\.\. ignored(?:, (.*))?$")
CARGO_RUNNING = re.compile(r"^\s*(?:Running|Doc-tests) (\S+)")
PYTEST_SKIP = re.compile(r"^SKIPPED \[(\d+)\] (\S+?): (.*)$")
PYTEST_COUNT = re.compile(r"(\d+) (passed|failed|skipped|errors?)\b")


def read_cargo(text: str):
    passed = failed = 0
    missing, where = [], ""
    for line in text.splitlines():
        if m := CARGO_RUNNING.match(line):
            where = m.group(1)
        elif m := CARGO_IGNORED.match(line):
            missing.append((f"{where}: {m.group(1)}", m.group(2) or "marked #[ignore] without a reason"))
        elif m := CARGO_RESULT.search(line):
            passed, failed = passed + int(m.group(1)), failed + int(m.group(2))
    return passed, failed, missing


def read_pytest(text: str):
    counts = {"passed": 0, "failed": 0}
    missing = []
    for line in text.splitlines():
        if m := PYTEST_SKIP.match(line):
            n = int(m.group(1))
            missing.append((m.group(2) + (f" ({n} tests)" if n > 1 else ""), m.group(3)))
    closing = [ln for ln in text.splitlines() if re.search(r"\d+ (passed|failed)", ln) and " in " in ln]
    if closing:
        for n, what in PYTEST_COUNT.findall(closing[-1]):
            key = "failed" if what.startswith(("failed", "error")) else what
            counts[key] = counts.get(key, 0) + int(n)
    return counts["passed"], counts["failed"], missing


def main(argv) -> int:
    passed = failed = 0
    not_run = []
    for arg in argv:
        label, _, path = arg.partition("=")
        text = Path(path).read_text(errors="replace")
        p, f, missing = (read_cargo if label.startswith("cargo") else read_pytest)(text)
        passed, failed = passed + p, failed + f
        not_run += [(label, name, why) for name, why in missing]
    print("\n== what did not run ==")
    if not not_run:
        print("every test ran")
    for label, name, why in not_run:
        print(f"  [{label}] {name}: {why}")
    skipped = sum(int(m.group(1)) if (m := re.search(r"\((\d+) tests\)$", n)) else 1 for _, n, _ in not_run)
    print(f"summary: {passed} passed, {failed} failed, {skipped} skipped")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
