"""Colour conventions: linear Rec. 709 RGB throughout (docs/conventions.md)."""

from __future__ import annotations

import numpy as np

# the luminance of linear Rec. 709 RGB (ITU-R BT.709): how E's colour is reduced to one number
# for error estimates, convergence tests and power
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
