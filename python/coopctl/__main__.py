"""``python -m coopctl``: the same as the ``coopctl`` command."""

import sys

from coopctl.cli import main

sys.exit(main())
