"""The large mpQP laws, ours only: time per region as the partition grows (see benchmarks.mpqp)."""

from benchmarks.mpqp import main_large as main

__all__ = ["main"]
