"""C99 for a first-move law and its search tree: ``PREFIX.h`` and ``PREFIX.c``.

The generated code is self-contained: ``static const`` arrays, no heap, no libm, no global
that changes, ``<stdint.h>`` only (and the compiler's own SSE2 intrinsics header where the
target has SSE2; ``-DPREFIX_NO_SIMD`` builds the portable sums instead, with the same bits).
It evaluates exactly what the Python tree evaluates (the same node and region rows, the same
tolerances, the same order of operations), so a double build returns the same region and the
same move to round-off:

    int PREFIX_evaluate(const PREFIX_real *theta, PREFIX_real *u);

clamps theta into the law's box (O(p)), and, where the tree's rows span at most half of
theta's dimensions (``SearchTree.basis``), projects it on their span (z = B theta, the
lab tracking law's 17 entries to 8) and tests every row in those coordinates; returns the
region index (>= 0) and writes the first
move into ``u``; returns -1 when the clamped theta lies in no region (outside the law's
feasible set, or in a round-off gap of the partition) and then writes the law of the nearest
region of the leaf the walk reached (the one whose half-spaces theta violates least, as
``SearchTree.evaluate`` does): a search bounded by the leaf, never a scan of every region (see
:func:`worst_case`); returns -1 with ``u`` = 0 when theta holds NaN or inf.
Doubles are written as C99 hexadecimal literals (bit-exact); the float build rounds them.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from controllers.codegen.worst_case import header_comment, worst_case
from controllers.errors import ArtifactError, InvalidInputError
from controllers.tolerances import C_ROW_TOL

if TYPE_CHECKING:  # the generator reads the law's arrays; importing the solver stack is not needed
    from controllers.mpqp import FirstMoveLaw

REALS = ("double", "float")
TOL = C_ROW_TOL  #: region-row slack per arithmetic (the Python tree's for double)


@dataclass
class CCode:
    """Generated C: the header and source text, with the figures of what they hold."""

    prefix: str
    real: str
    header: str
    source: str
    stats: dict = field(default_factory=dict)

    def write(self, folder: str | Path, extra_header: str = "", extra_source: str = "") -> tuple[Path, Path]:
        """Write ``PREFIX.h`` and ``PREFIX.c`` into ``folder`` (``extra_*`` appended, e.g. a
        controller step around the law); returns their paths."""
        folder = Path(folder)
        h, c = folder / f"{self.prefix}.h", folder / f"{self.prefix}.c"
        guard = f"{self.prefix.upper()}_H"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            end = f"#endif /* {guard} */\n"
            h.write_text(self.header.replace(end, extra_header + end))
            c.write_text(self.source + extra_source)
        except OSError as exc:
            raise ArtifactError(f"cannot write the C code to {folder}: {exc.strerror or exc}") from None
        return h, c


def c_literal(value: float, real: str) -> str:
    """A C literal of ``value``: exact hexadecimal for double, a float constant for float."""
    if real == "double":
        v = float(value)
        return "0.0" if v == 0.0 else v.hex()
    f = float(np.float32(value))
    text = f"{f:.9g}"
    return text + ("f" if any(ch in text for ch in ".e") else ".0f")


def _array(ctype: str, name: str, values: np.ndarray, real: str | None = None, per_line: int = 6) -> str:
    flat = np.asarray(values).ravel()
    if flat.size == 0:  # C forbids empty arrays: one unused element
        flat = np.zeros(1, dtype=flat.dtype)
    dims = f"[{flat.size}]"  # flat (row-major): C99 with -Wextra wants braces per dimension otherwise
    items = [c_literal(v, real) for v in flat] if real else [str(int(v)) for v in flat]
    lines = [", ".join(items[i:i + per_line]) for i in range(0, len(items), per_line)]
    return f"static const {ctype} {name}{dims} = {{\n  " + ",\n  ".join(lines) + "\n};\n"


def _int_type(values: np.ndarray) -> str:
    lo, hi = (int(values.min()), int(values.max())) if np.size(values) else (0, 0)
    for ctype, a, b in (("int8_t", -128, 127), ("uint8_t", 0, 255), ("int16_t", -32768, 32767),
                        ("uint16_t", 0, 65535), ("int32_t", -2 ** 31, 2 ** 31 - 1)):
        if a <= lo and hi <= b:
            return ctype
    return "int64_t"


def check_prefix(prefix: str) -> str:
    """``prefix`` when it is a C identifier, else InvalidInputError (before any work)."""
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,40}", prefix or ""):
        raise InvalidInputError(f"the C prefix must be an identifier (letters, digits, _), got {prefix!r}")
    return prefix


def check_real(real: str) -> str:
    """``real`` when it is a C floating type the generator writes, else InvalidInputError."""
    if real not in REALS:
        raise InvalidInputError(f"real must be one of {REALS}, got {real!r}")
    return real


def generate(law: FirstMoveLaw, tree, prefix: str = "empc", real: str = "double") -> CCode:
    """C code for ``law`` located by ``tree`` (a SearchTree over the same regions)."""
    prefix, real = check_prefix(prefix), check_real(real)
    p, m, n_regions = law.p, law.m, len(law)
    if tree.region_ab.shape[0] != law.A.shape[0] or tree.law.shape[0] != n_regions:
        raise InvalidInputError("the search tree was built over other regions than this law")
    starts = tree.leaf_range[:, 0]
    if tree.leaf_range.size and not np.array_equal(starts[1:], tree.leaf_range[:-1, 1]):
        raise InvalidInputError("the tree's leaves are not stored contiguously")
    leaf_start = np.concatenate([starts, tree.leaf_range[-1:, 1]]) if tree.leaf_range.size else np.zeros(1)
    tree = tree.with_leaf_rows()  # the same answers from the rows the leaves' cells do not imply
    item_start, item_rows = tree.leaf_rows()
    # a kept row is stored as its place in its region (a byte for regions of up to 256 rows)
    owner = np.repeat(np.asarray(tree.leaf_items, dtype=np.int64), np.diff(item_start))
    item_rows = np.asarray(item_rows, dtype=np.int64) - np.asarray(law.offsets, dtype=np.int64)[owner]
    P = prefix
    arrays = {
        "box_lo": (law.theta_lb, True), "box_hi": (law.theta_ub, True),
        "node_ab": (tree.rows_z(tree.node_ab), True), "node_child": (tree.child, False),
        "leaf_start": (leaf_start, False), "leaf_items": (tree.leaf_items, False),
        "item_start": (item_start, False), "item_rows": (item_rows, False),
        "region_ab": (tree.rows_z(np.hstack([law.A, law.b[:, None]])), True),
        "region_start": (law.offsets, False),
        "region_law": (law.law_of, False), "law": (law.laws, True),
        "leaf_single": (tree.leaf_single, False),
    }
    q = tree.q  # the rows' coordinates z = basis theta (q = p: theta itself, no basis)
    if tree.basis is not None:
        arrays["basis"] = (np.hstack([tree.basis, np.zeros((q, 1))]), True)
    if law.clamp:
        arrays.update(bound_ab=(law.bounds, True), bound_comp=(law.bound_comp, False),
                      bound_upper=(law.bound_upper.astype(np.int64), False))
    data, nbytes = [], 0
    real_size = 8 if real == "double" else 4
    for name, (values, is_real) in arrays.items():
        ctype = f"{P}_real" if is_real else _int_type(np.asarray(values))
        data.append(_array(ctype, f"{P}_{name}", values, real if is_real else None))
        bits = re.search(r"\d+", ctype)
        size = real_size if is_real or bits is None else int(bits.group()) // 8
        nbytes += max(np.size(values), 1) * size
    stats = {"regions": n_regions, "laws": int(law.laws.shape[0]), "nodes": int(tree.node_ab.shape[0]),
             "leaves": int(tree.leaf_range.shape[0]), "depth": int(tree.stats.get("depth", 0)),
             "rows": int(law.A.shape[0]), "leaf_rows": int(item_rows.size), "data_bytes": nbytes,
             "real": real, "clamp": bool(law.clamp), "row_coordinates": q}
    stats["worst_case"] = worst_case(tree, law, real)
    return CCode(prefix, real, _header(P, real, p, m, n_regions, stats),
                 _source(P, real, p, q, law.clamp, law.bounds.shape[0], "".join(data),
                         tree.leaf_range.shape[0]),
                 stats)


def _header(P: str, real: str, p: int, m: int, n_regions: int, stats: dict) -> str:
    guard = f"{P.upper()}_H"
    return f"""/* {P}.h: explicit MPC first-move law, generated by heli-twin (controllers.codegen).
 * {n_regions} regions, {stats['laws']} distinct laws, search tree of {stats['nodes']} nodes
 * (depth {stats['depth']}), {stats['data_bytes']} bytes of {real} data{', first move clamped into its bounds'
                                                                     if stats['clamp'] else ''}.
 * Self-contained C99: static const data, no heap, no libm, no mutable globals.
{header_comment(stats["worst_case"])} */
#ifndef {guard}
#define {guard}

#define {P}_WORST_ROWS {stats["worst_case"]["rows"]} /* half-space rows one evaluation tests, at most */

#define {P}_N_THETA {p}
#define {P}_N_U {m}
#define {P}_N_REGIONS {n_regions}

typedef {real} {P}_real;

/* The first move u (N_U entries) of the explicit law at the parameter theta (N_THETA entries),
 * clamped into the law's box first.  Returns the index (>= 0) of the region holding theta.
 * Returns -1 when theta lies in no region (outside the law's feasible set): u is then the law
 * of the nearest region of the leaf the search reached (as the Python controller does).
 * Returns -1 with u set to 0 when theta holds NaN or inf. */
int {P}_evaluate(const {P}_real *theta, {P}_real *u);

#endif /* {guard} */
"""


def _source(P: str, real: str, p: int, q: int, clamp: bool, n_bounds: int, data: str, n_leaves: int) -> str:
    """The .c file: the data, then the routines, smallest first (rows tested in q coordinates)."""
    return (f"""/* {P}.c: generated by heli-twin (controllers.codegen); see {P}.h. */
#include <stdint.h>
#include "{P}.h"

{data}
#define {P}_TOL (({P}_real){TOL[real]!r})
#ifndef {P}_COUNT_ROW /* a hook for instrumented builds: called once per half-space row tested */
#define {P}_COUNT_ROW() ((void)0)
#endif
""" + (_clamp_code(P, p, n_bounds) if clamp else "") + _law_code(P, p, clamp) + _rows_code(P, q, real)
            + (_slack_code(P, p, real, name="dot", count=False) if q < p else "")
            + _locate_code(P, q, n_leaves, real) + _evaluate_code(P, p, q, n_leaves))


def _clamp_code(P: str, p: int, n_bounds: int) -> str:
    """Clamp u into the first move's affine bounds (clipped laws)."""
    p1 = p + 1
    return f"""
static void {P}_clamp(const {P}_real *theta, {P}_real *u)
{{
  int k, i;
  for (k = 0; k < {n_bounds}; ++k) {{
    {P}_real v = {P}_bound_ab[k * {p1} + {p}];
    for (i = 0; i < {p}; ++i) v += {P}_bound_ab[k * {p1} + i] * theta[i];
    if ({P}_bound_upper[k]) {{
      if (u[{P}_bound_comp[k]] > v) u[{P}_bound_comp[k]] = v;
    }} else if (u[{P}_bound_comp[k]] < v) {{
      u[{P}_bound_comp[k]] = v;
    }}
  }}
}}
"""


def _law_code(P: str, p: int, clamp: bool) -> str:
    """The first move of a region's law (the constant first, then the terms in order, as Python:
    the same bits; a pairwise sum would be shorter but differs by up to 2e-12 on the tracking
    law, where terms cancel)."""
    p1 = p + 1
    clamp_call = f"\n  {P}_clamp(theta, u);" if clamp else ""
    return f"""
static void {P}_law_at(int r, const {P}_real *theta, {P}_real *u)
{{
  int j, i;
  const int k = (int){P}_region_law[r];
  for (j = 0; j < {P}_N_U; ++j) {{
    {P}_real s = {P}_law[(k * {P}_N_U + j) * {p1} + {p}];
    for (i = 0; i < {p}; ++i) s += {P}_law[(k * {P}_N_U + j) * {p1} + i] * theta[i];
    u[j] = s;
  }}{clamp_call}
}}
"""


def _rows_code(P: str, p: int, real: str = "double") -> str:
    """Half-space tests: a row's slack (:func:`_slack_code`) and a node's turn."""
    return _slack_code(P, p, real) + f"""
static int {P}_left(const {P}_real *ab, const {P}_real *t)
{{
  return {P}_slack(ab, t) <= 0;
}}
"""


def pairwise(items: list[str], add) -> str:
    """The sum of ``items`` in the tree's order: adjacent pairs, level by level, an odd last
    item carried up unchanged (``add(x, y)`` writes one addition)."""
    while len(items) > 1:
        nxt = [add(items[k], items[k + 1]) for k in range(0, len(items) - 1, 2)]
        items = nxt + ([items[-1]] if len(items) % 2 else [])
    return items[0]


def _slack_code(P: str, p: int, real: str, name: str = "slack", count: bool = True) -> str:
    """a'theta - b of a row [a | b] (a node's or a region's), as the Python tree sums it
    (``tree._slack``): the terms a_i theta_i and -b in pairs, even and odd positions apart, each
    in a pairwise tree, then even + odd, then the last term when p + 1 is odd; so the same bits.
    With SSE2 the even and odd halves are the two lanes of the vectors (theta's entry p taken as
    -1), and ``-DPREFIX_NO_SIMD`` builds the same sum in scalars. The chain of additions a node's
    turn waits on is about log2 p long, and nothing is stored and reloaded. ``name``: the
    function's (``PREFIX_dot`` projects theta on the rows' span, a row [B_i | 0] of p + 1, as the
    Python tree does); ``count``: whether a call counts as a half-space row."""
    q = p + 1
    tally = f"  {P}_COUNT_ROW();\n" if count else ""
    half = q // 2

    def term(i: int) -> str:
        return f"ab[{i}] * t[{i}]" if i < p else f"-ab[{p}]"

    even = pairwise([term(2 * k) for k in range(half)], lambda x, y: f"({x} + {y})")
    odd = pairwise([term(2 * k + 1) for k in range(half)], lambda x, y: f"({x} + {y})")
    last = f" - ab[{p}]" if q % 2 else ""
    portable = f"""static {P}_real {P}_{name}(const {P}_real *ab, const {P}_real *t)
{{
{tally}  return ({even} + {odd}){last};
}}"""
    if real != "double":
        return "\n" + portable + "\n"
    lines = []
    for k in range(half):
        i = 2 * k
        x = f"_mm_loadu_pd(t + {i})" if i + 1 < p else "tail"
        lines.append(f"  const __m128d v{k} = _mm_mul_pd(_mm_loadu_pd(ab + {i}), {x});")
    out: list[str] = []

    def add(x: str, y: str) -> str:
        name = f"w{len(out)}"
        out.append(f"  const __m128d {name} = _mm_add_pd({x}, {y});")
        return name

    top = pairwise([f"v{k}" for k in range(half)], add)
    tail = f"  const __m128d tail = _mm_set_pd(-1.0, t[{p - 1}]);\n" if p % 2 else ""
    simd = (tally + tail + "\n".join(lines + out)
            + f"\n  return _mm_cvtsd_f64(_mm_add_sd({top}, _mm_unpackhi_pd({top}, {top}))){last};")
    return f"""
#if defined(__SSE2__) && !defined({P}_NO_SIMD)
#include <emmintrin.h>
static {P}_real {P}_{name}(const {P}_real *ab, const {P}_real *t)
{{
{simd}
}}
#else
{portable}
#endif
"""


def _fetch_code(P: str, p: int, real: str) -> str:
    """A hint to fetch a row into the cache (GCC and clang; nothing elsewhere: the same answers).

    A leaf's regions are tested in turn, each on its first kept row, a row in a 1.4 MB table (the
    lab tracking law) that the search reaches in no order a hardware prefetcher follows; asking
    for the row of the region a few places on lets those misses overlap. On the lab tracking law
    (10^6 uniform theta, this project's 2-core machine, two interleaved runs of the same day): max
    18.9 to 11.9 us and 14.3 to 11.7 us, p99 1.25 to 0.91 us and 0.94 to 0.90 us; 2 to 8 places
    on gave about the same, 4 is taken. Fetching both children's rows on the walk did not help."""
    per_line = 64 // (8 if real == "double" else 4)  # reals in a 64-byte cache line
    points = sorted({*range(0, p + 1, per_line), p})  # and b, the last: a row may straddle one more line
    fetches = " ".join(f"__builtin_prefetch(ab + {k});" for k in points)
    return f"""
#ifndef {P}_AHEAD
#define {P}_AHEAD 4 /* regions of a leaf ahead of the test whose first row is fetched */
#endif
#if defined(__GNUC__) || defined(__clang__)
static void {P}_fetch_row(const {P}_real *ab) {{ {fetches} }}
#else
static void {P}_fetch_row(const {P}_real *ab) {{ (void)ab; }}
#endif
"""


def _locate_code(P: str, p: int, n_leaves: int, real: str) -> str:
    """The regions tested before the walk (the last leaf, which no node reaches), the walk down
    the tree, the leaf's region tests and the leaf's nearest region: as the Python tree."""
    p1 = p + 1
    return _fetch_code(P, p, real) + f"""
/* the first region of leaf lf whose rows (those its cell does not imply) theta satisfies; the
   first row of the region {P}_AHEAD places on is fetched meanwhile */
static int {P}_leaf(int lf, const {P}_real *theta)
{{
  int k;
  const int last = (int){P}_leaf_start[lf + 1];
  for (k = (int){P}_leaf_start[lf]; k < last; ++k) {{
    const int r = (int){P}_leaf_items[k], end = (int){P}_item_start[k + 1];
    const {P}_real *ab = {P}_region_ab + (long)(int){P}_region_start[r] * {p1};
    int j = (int){P}_item_start[k];
    if (k + {P}_AHEAD < last) {{
      const int k2 = k + {P}_AHEAD;
      {P}_fetch_row({P}_region_ab + ((long)(int){P}_region_start[(int){P}_leaf_items[k2]]
                                     + (int){P}_item_rows[(int){P}_item_start[k2]]) * {p1});
    }}
    while (j < end && {P}_slack(ab + (int){P}_item_rows[j] * {p1}, theta) <= {P}_TOL) ++j;
    if (j == end) return r;
  }}
  return -1;
}}

/* the region of leaf lf whose kept rows theta violates least (theta is in the leaf's cell,
   which implies the others), the first of equal ones; -1 for a leaf without regions */
static int {P}_leaf_nearest(int lf, const {P}_real *theta)
{{
  int k, best = -1;
  {P}_real least = 0;
  for (k = (int){P}_leaf_start[lf]; k < (int){P}_leaf_start[lf + 1]; ++k) {{
    const {P}_real *ab = {P}_region_ab + (long)(int){P}_region_start[(int){P}_leaf_items[k]] * {p1};
    {P}_real worst = -1e30;
    int j;
    for (j = (int){P}_item_start[k]; j < (int){P}_item_start[k + 1]; ++j) {{
      const {P}_real s = {P}_slack(ab + (int){P}_item_rows[j] * {p1}, theta);
      if (s > worst) worst = s;
    }}
    if (best < 0 || worst < least) {{
      best = (int){P}_leaf_items[k];
      least = worst;
    }}
  }}
  return best;
}}

/* the region holding theta (-1: none), and the leaf searched last in *lf */
static int {P}_locate(const {P}_real *theta, int *lf)
{{
  int node = 0, r;
  *lf = {n_leaves - 1};
  r = {P}_leaf({n_leaves - 1}, theta); /* the regions that hold most of the box, before the walk */
  if (r >= 0) return r;
  while (node >= 0) {{
    node = {P}_left({P}_node_ab + node * {p1}, theta) ? (int){P}_node_child[2 * node]
                                                     : (int){P}_node_child[2 * node + 1];
  }}
  *lf = -node - 1;
  if ({P}_leaf_single[*lf] >= 0) return (int){P}_leaf_single[*lf]; /* one first move for the leaf */
  return {P}_leaf(*lf, theta);
}}
"""


def _evaluate_code(P: str, p: int, q: int, n_leaves: int) -> str:
    """The public entry: NaN/inf out; theta clamped into the box, then its coordinates z in the
    rows' span (q < p); the located region's law, else the law of the nearest region of the leaf
    the walk reached (a bounded search)."""
    if q < p:
        z_decl = f"\n  {P}_real z[{q}];"
        z_code = f"\n  for (i = 0; i < {q}; ++i) z[i] = {P}_dot({P}_basis + i * {p + 1}, t);"
        z = "z"
    else:
        z_decl, z_code, z = "", "", "t"
    return f"""
int {P}_evaluate(const {P}_real *theta, {P}_real *u)
{{
  int i, r, lf;
  {P}_real t[{p}];{z_decl}
  for (i = 0; i < {p}; ++i) {{
    const {P}_real v = theta[i];
    if (!(v - v == 0)) {{ /* NaN or inf */
      for (r = 0; r < {P}_N_U; ++r) u[r] = 0;
      return -1;
    }}
    t[i] = v < {P}_box_lo[i] ? {P}_box_lo[i] : (v > {P}_box_hi[i] ? {P}_box_hi[i] : v);
  }}{z_code}
  r = {P}_locate({z}, &lf);
  if (r >= 0) {{
    {P}_law_at(r, t, u);
    return r;
  }}
  r = {P}_leaf_nearest(lf, {z});
  if (r < 0) r = {P}_leaf_nearest({n_leaves - 1}, {z});
  {P}_law_at(r < 0 ? 0 : r, t, u);
  return -1;
}}
"""
