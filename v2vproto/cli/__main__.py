"""``python -m v2vproto.cli``: the same as the ``v2v`` command."""

import sys

from . import main

sys.exit(main())
