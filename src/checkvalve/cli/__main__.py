"""``python -m checkvalve.cli``: the ``calibrate`` command line."""

import sys

from checkvalve.cli import main

sys.exit(main())
