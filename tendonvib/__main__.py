"""``python -m tendonvib``: the same as the ``tendonvib`` command."""

import sys

from tendonvib.cli import main

sys.exit(main())
