"""``python -m smc_control.cli``: the ``smc_control`` command."""

import sys

from . import main

sys.exit(main())
