"""``python -m vfc``: the ``vfc`` command."""

import sys

from vfc.app.cli import main

sys.exit(main())
