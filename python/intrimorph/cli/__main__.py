"""``python -m intrimorph.cli``."""

import sys

from . import main

sys.exit(main())
