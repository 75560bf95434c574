"""Generated laws timed side by side in one driver, for comparing variants on a loaded machine.

Separate runs of :mod:`controllers.codegen.harness` on a shared 2-core machine differ by 30 % and
more in their p99 as the host's load drifts, which hides a change of 5 %. Here the laws (each
``PREFIX.c`` with its ``PREFIX.h`` beside it, prefixes distinct, the same parameters) are linked
into one driver that evaluates them in turn on chunks of the same points, the order of the laws
rotated from chunk to chunk and pass to pass, and keeps each point's fastest call of all passes
for each law: the load a law meets is the load the others meet within seconds. Two copies of one
law give the same median and p99 to the nanosecond (the lab tracking law, 10^6 points, five
passes), so a ratio within one run is firm where the absolute figures are not.

    side_by_side([src_a, src_b], thetas, folder) -> [Timing, Timing]
"""

from __future__ import annotations

import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controllers.codegen.build import STRICT, compile_c
from controllers.codegen.harness import NOW_NS
from controllers.errors import CompilerError, InvalidInputError

CHUNK = 50_000  #: points a law evaluates before the next law's turn (its tables warm up in a few)


@dataclass(frozen=True)
class Timing:
    """One law's figures over the points: ns per call (each point's fastest pass), and regions."""

    prefix: str
    median_ns: float
    p99_ns: float
    p999_ns: float
    max_ns: float
    regions: np.ndarray


def _driver(prefixes: list[str], p: int, m: int, passes: int, chunk: int) -> str:
    v = len(prefixes)
    includes = "".join(f'#include "{P}.h"\n' for P in prefixes)
    wraps = "".join(f"""static int call_{k}(const double *th, double *u)
{{
  {P}_real t[{p}], w[{m}];
  int i, r;
  for (i = 0; i < {p}; ++i) t[i] = ({P}_real)th[i];
  r = {P}_evaluate(t, w);
  for (i = 0; i < {m}; ++i) u[i] = (double)w[i];
  return r;
}}
""" for k, P in enumerate(prefixes))
    calls = ", ".join(f"call_{k}" for k in range(v))
    return f"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
{includes}
typedef int (*law_fn)(const double *, double *);
{wraps}
{NOW_NS}
int main(int argc, char **argv)
{{
  law_fn laws[{v}] = {{ {calls} }};
  long n, k, j, s, r, v2;
  double *theta, *best, u[{m}], t0, dt, overhead = 1e30;
  int *region;
  volatile double sink = 0;
  FILE *f;
  if (argc < 3) return 2;
  f = fopen(argv[1], "rb");
  if (!f) return 3;
  fseek(f, 0, SEEK_END);
  n = ftell(f) / (long)(sizeof(double) * {p});
  fseek(f, 0, SEEK_SET);
  theta = malloc(sizeof(double) * (size_t)(n * {p} + 1));
  best = malloc(sizeof(double) * (size_t)(n * {v} + 1));
  region = malloc(sizeof(int) * (size_t)(n * {v} + 1));
  if (!theta || !best || !region || fread(theta, sizeof(double), (size_t)(n * {p}), f) != (size_t)(n * {p}))
    return 4;
  fclose(f);
  for (k = 0; k < 1000; ++k) {{ t0 = now_ns(); dt = now_ns() - t0; if (dt < overhead) overhead = dt; }}
  for (k = 0; k < n * {v}; ++k) best[k] = 1e300;
  for (r = 0; r < {passes}; ++r)
    for (s = 0; s < n; s += {chunk})
      for (k = 0; k < {v}; ++k) {{
        v2 = (k + r + s / {chunk}) % {v}; /* the laws' order rotates */
        for (j = s; j < s + {chunk} && j < n; ++j) {{
          t0 = now_ns();
          region[j * {v} + v2] = laws[v2](theta + j * {p}, u);
          dt = now_ns() - t0 - overhead;
          sink += u[0];
          if (dt < best[j * {v} + v2]) best[j * {v} + v2] = dt;
        }}
      }}
  f = fopen(argv[2], "wb");
  if (!f || fwrite(best, sizeof(double), (size_t)(n * {v}), f) != (size_t)(n * {v})
      || fwrite(region, sizeof(int), (size_t)(n * {v}), f) != (size_t)(n * {v})) return 5;
  fclose(f);
  free(theta);
  free(best);
  free(region);
  return sink < -1e300;
}}
"""


def _sizes(header: Path, prefix: str) -> tuple[int, int]:
    text = header.read_text()
    found = [re.search(rf"#define {prefix}_{name} (\d+)", text) for name in ("N_THETA", "N_U")]
    if not all(found):
        raise InvalidInputError(f"{header} is not a generated law's header (no {prefix}_N_THETA, _N_U)")
    return int(found[0].group(1)), int(found[1].group(1))  # type: ignore[union-attr]


def side_by_side(sources: list[str | Path], thetas: np.ndarray, folder: str | Path, *,
                 passes: int = 5, chunk: int = CHUNK) -> list[Timing]:
    """Time the generated laws ``sources`` (``PREFIX.c`` files, their headers beside them) on the
    same ``thetas`` (n x N_THETA), side by side in one driver (``cc -O2``, the harness's flags):
    a :class:`Timing` per law, in the order given."""
    paths = [Path(s) for s in sources]
    prefixes = [s.stem for s in paths]
    if len(paths) < 1 or len(set(prefixes)) != len(prefixes):
        raise InvalidInputError(f"the laws need distinct prefixes (file names), got {prefixes}: generate "
                                "each variant with its own prefix=")
    if passes < 1 or chunk < 1:
        raise InvalidInputError(f"passes and chunk must be at least 1, got {passes} and {chunk}")
    sizes = {_sizes(s.with_suffix(".h"), P) for s, P in zip(paths, prefixes)}
    if len(sizes) != 1:
        raise InvalidInputError(f"the laws differ in their parameters or moves: {sorted(sizes)}")
    p, m = sizes.pop()
    thetas = np.ascontiguousarray(thetas, dtype=np.float64)
    if thetas.ndim != 2 or thetas.shape[1] != p or thetas.shape[0] == 0:
        raise InvalidInputError(f"thetas must be n x {p} with n >= 1, got shape {thetas.shape}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    driver = folder / "side_by_side.c"
    driver.write_text(_driver(prefixes, p, m, passes, chunk))
    includes = tuple(f"-I{d}" for d in dict.fromkeys(s.parent for s in paths))
    exe = compile_c([driver, *paths], folder / "side_by_side", shared=False, flags=STRICT, extra=includes)
    inp, out = folder / "side_by_side_theta.bin", folder / "side_by_side_out.bin"
    thetas.tofile(inp)
    proc = subprocess.run([str(exe), str(inp), str(out)], capture_output=True, text=True, timeout=3600)
    if proc.returncode != 0:
        raise CompilerError(f"{exe} exited {proc.returncode}: {proc.stderr[-3000:]}")
    n, v = thetas.shape[0], len(paths)
    raw = out.read_bytes()
    best = np.frombuffer(raw[:8 * n * v], dtype=np.float64).reshape(n, v)
    region = np.frombuffer(raw[8 * n * v:], dtype=np.int32).reshape(n, v)
    return [Timing(P, float(np.median(best[:, k])), float(np.percentile(best[:, k], 99)),
                   float(np.percentile(best[:, k], 99.9)), float(best[:, k].max()), region[:, k].astype(int))
            for k, P in enumerate(prefixes)]
