"""Thin entry point kept for old commands: ``python -m aeromap_fg.benchmarks.adapter`` is the benchmark."""

import sys

from aeromap_fg.benchmarks.adapter import main

if __name__ == "__main__":
    sys.exit(main())
