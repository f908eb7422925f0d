"""Allow ``python -m ipt_nav``."""

import sys

from ipt_nav.cli import main

sys.exit(main())
