"""python -m mpa_planner.core: the mpa-planner command line."""

import sys

from .cli import main

sys.exit(main())
