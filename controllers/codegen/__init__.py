"""Code generation for explicit laws: self-contained C99 for a first-move law and its search
tree (``c_law``), the compiler helpers that build and load it (``build``), a timing driver
(``harness``) and one that times several variants of a law side by side (``side_by_side``).

Knows nothing of helicopters; imports only ``controllers.errors`` and ``controllers.mpqp``.
"""

from controllers.codegen.c_law import CCode, generate

__all__ = ["CCode", "generate"]
