"""Thin entry point kept for old commands: ``python -m aeromap_fg.benchmarks.backend`` is the benchmark."""

import sys

from aeromap_fg.benchmarks.backend import main

if __name__ == "__main__":
    sys.exit(main())
