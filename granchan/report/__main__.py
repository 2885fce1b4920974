"""``python -m granchan.report -o figures/REPORT.md [--cache DIR] [--jobs N] [--no-study]``."""

import sys

from granchan.report.study import main

sys.exit(main())
