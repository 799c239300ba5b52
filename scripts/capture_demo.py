"""The performance-capture demo, headless; the code is scripts/demos/capture.py, `--help` says how to run it."""
from demos.capture import main

if __name__ == "__main__":
    raise SystemExit(main())
