"""texval: texture-mapping techniques measured against a Mitsuba reference.

Importing texval sets ``OPENBLAS_NUM_THREADS=1`` unless it is already set
(before numpy is imported, which reads it once): texval's matrix products
are thin, (N, 3) by (3, 3), so a second BLAS thread buys nothing, and on
a machine whose cores are busy it waits for one: transforming a sphere of
164 k vertices took 0.2 to 0.6 s with OpenBLAS's threads and 0.02 s
with one. The products are the same, bit for bit.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"
