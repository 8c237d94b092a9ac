"""Thin entry point kept for old commands: ``python -m aeromap_fg.benchmarks.registration`` is the benchmark."""

import sys

from aeromap_fg.benchmarks.registration import main

if __name__ == "__main__":
    sys.exit(main())
