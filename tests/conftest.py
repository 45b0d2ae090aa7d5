import os

import matplotlib

matplotlib.use("Agg")
os.environ.setdefault("NUMBA_DISABLE_JIT", "0")
