"""The project's benchmarks (``make bench``, ``python -m benchmarks NAME``)."""

#: the seed of the parameters a benchmark times a law's search on. Not 0: the search tree's
#: builder draws its 50 000 ordering samples from ``default_rng(0)``, so points drawn from that
#: seed begin with the very samples the leaves were ordered on (43 % of the codegen bench's
#: 100 000 tracking points were, before 2026-12-21)
EVAL_SEED = 20261221
