"""``python -m dsc_framework``: the same command line as ``dsc-sim``."""

import sys

from .cli import main

sys.exit(main())
