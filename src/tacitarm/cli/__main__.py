"""``python -m tacitarm.cli``: the ``tacitarm`` command."""

import sys

from tacitarm.cli import main

sys.exit(main())
