"""Which platform check runs where: the builds are inspected on the machine that built them (Linux:
scripts/release.sh), the Windows module is compared with the Linux one under Windows (scripts/test_windows.sh)."""
import sys

collect_ignore = ["test_wheels.py", "test_release.py"] if sys.platform == "win32" else ["test_same_as_linux.py"]
