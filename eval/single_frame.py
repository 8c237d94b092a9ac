"""Thin entry point kept for old commands: ``python -m aeromap_fg.benchmarks.single_frame`` is the benchmark."""

import sys

from aeromap_fg.benchmarks.single_frame import main

if __name__ == "__main__":
    sys.exit(main())
