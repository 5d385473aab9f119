"""``python -m viip.cli``: the same as the ``viip`` command."""

import sys

from . import main

sys.exit(main())
