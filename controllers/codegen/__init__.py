"""Code generation for explicit laws: self-contained C99 for a first-move law and its search
tree (``c_law``), and the compiler helpers that build and load it (``build``).

Knows nothing of helicopters; imports only ``controllers.errors`` and ``controllers.mpqp``.
"""

from controllers.codegen.c_law import CCode, generate

__all__ = ["CCode", "generate"]
