"""Run the offline command line: ``python -m building_vibration``."""

import sys

from building_vibration.cli import main

sys.exit(main())
