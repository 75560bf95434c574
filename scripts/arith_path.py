"""Print the arithmetic path this process runs on: numpy's SIMD kernels in use, OpenBLAS's core,
numba's target CPU (``make test-portable`` shows it before each variant)."""

import os

import numba
import numpy as np
from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

dispatch = [name for name in __cpu_dispatch__ if __cpu_features__.get(name)]
print(f"numpy {np.__version__}: dispatched kernels in use {dispatch or 'none (baseline only)'}; "
      f"OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', '(auto)')}; "
      f"numba {numba.__version__} target CPU {numba.config.CPU_NAME or '(host)'}")
