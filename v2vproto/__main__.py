"""``python -m v2vproto``: the same as the ``v2v`` command."""

import sys

from .cli import main

sys.exit(main())
