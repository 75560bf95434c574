"""``make bench``: every benchmark script in turn (``python -m benchmarks [NAME ...]``)."""

from __future__ import annotations

import importlib
import os
import sys

from benchmarks.record import recorded

# one BLAS thread, as Dask's workers run (distributed's nanny sets these before a worker starts):
# on 2 cores a second OpenBLAS thread spins after each small matrix product and takes the core a
# measurement runs on (the loop's CPU time rose by 1.4x with it)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

SUBJECTS = ("twin", "mpqp", "online", "codegen", "loop", "controller_call", "render", "campaign",
            "identify")  #: the default run (< 15 min)
#: by name only: the tracking N=3 and Ts=0.05 N=5 laws (~9 min); 100 random mpQPs beside PPOPT (~25 min);
#: preview and move blocking on both profiles (~30 min on a cold cache, the search trees of the large laws)
EXTRA = ("mpqp_large", "mpqp_random", "preview")


def main(argv: list[str] | None = None) -> int:
    names = (argv if argv is not None else sys.argv[1:]) or list(SUBJECTS)
    if any(n in ("-h", "--help") for n in names):
        print(f"usage: python -m benchmarks [SUBJECT ...]; subjects: {', '.join(SUBJECTS + EXTRA)} "
              f"(default: {', '.join(SUBJECTS)})")
        return 0
    for name in names:
        if name not in SUBJECTS + EXTRA:
            print(f"error: unknown benchmark {name!r}; valid: {', '.join(SUBJECTS + EXTRA)}", file=sys.stderr)
            return 2
        print(f"\n=== benchmark: {name} ===", flush=True)
        with recorded(name):  # its output also goes into docs/benchmarks.md
            importlib.import_module(f"benchmarks.{name}").main()
    return 0


if __name__ == "__main__":
    sys.exit(main())
