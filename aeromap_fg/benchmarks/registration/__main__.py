"""``python -m aeromap_fg.benchmarks.registration``."""

import sys

from .cli import main

sys.exit(main())
