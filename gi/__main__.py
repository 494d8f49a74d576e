"""`python -m gi` is `gi-bake`."""

import sys

from gi_entry import bake

if __name__ == "__main__":
    sys.argv[0] = "gi-bake"
    bake()
