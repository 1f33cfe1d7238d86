"""``python -m t1taichi`` runs the command line."""

import sys

from t1taichi.cli import main

sys.exit(main())
