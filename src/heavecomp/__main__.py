"""``python -m heavecomp``: the command line."""

import sys

from heavecomp.cli import main

sys.exit(main())
