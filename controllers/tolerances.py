"""The tolerances the explicit law is evaluated with, in one place: the Python search tree, the
solution's point location and the generated C read them from here, so the C law and the Python
law accept the same points (tests compare them), and the solver builds regions to match.

All are on unit-norm rows (a slack in the units of theta) unless a docstring says otherwise.
"""

from __future__ import annotations

ROW_TOL = 1e-9  #: slack of a half-space test on a region's unit row (build, tree, location)
LOCATE_TOL = 1e-9  #: slack allowed on region rows when locating a point in the solution
NEAREST_TIE = 1e-9  #: violations this close tie in ``nearest`` (the lowest index wins)
GAP_TOL = 1e-6  #: a point this close to some region (but in none) takes that region's law
RADIUS_TOL = 1e-7  #: Chebyshev radius (relative to the box scale) below which a region is thin
INFEASIBLE_TOL = 1e-12  #: least constraint violation (unit rows) above which a point is infeasible
#: the generated C's tolerances per arithmetic: double as the Python law's, float looser (its
#: round-off on a unit row of a parameter of size 10 is ~1e-6)
C_ROW_TOL = {"double": ROW_TOL, "float": 1e-6}
