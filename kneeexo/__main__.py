"""``python -m kneeexo``: the same as the ``kneeexo`` command."""

import sys

from kneeexo.cli import main

sys.exit(main())
