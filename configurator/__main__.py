"""``python -m configurator``: the command line."""

import sys

from .cli._cli import main

sys.exit(main())
