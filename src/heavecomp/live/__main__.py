"""``python -m heavecomp.live``: the ``live`` subcommand on its own."""

import sys

from heavecomp.live.cli import main

sys.exit(main())
