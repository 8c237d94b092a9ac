"""``python -m aeromap_fg`` runs the command line."""

import sys

from aeromap_fg.cli import main

sys.exit(main())
