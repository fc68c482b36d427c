"""The independent exponential the transient and liftoff kernels are checked against."""

import numpy as np


def reference_expm(m, squarings=8, terms=30):
    """exp(m) by Taylor series plus squaring in extended precision (x87 long double)."""
    m = m.astype(np.longdouble) / 2**squarings
    term = np.eye(4, dtype=np.longdouble)
    out = term.copy()
    for j in range(1, terms):
        term = term @ m / j
        out = out + term
    for _ in range(squarings):
        out = out @ out
    return out
