"""``python -m generator.bench``: the benchmark runner without the ``multiarm`` entry point."""

import sys

from .cli import main

sys.exit(main())
