"""``python -m ccdmpc.cli``."""

import sys

from ccdmpc.cli import main

sys.exit(main())
