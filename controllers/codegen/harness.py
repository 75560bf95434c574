"""A C driver for generated laws: evaluates a file of parameters, for tests (sanitizer builds) and
for timing.

    driver THETA_FILE OUT_FILE [REPEAT]

THETA_FILE holds n x N_THETA doubles (raw, native order); OUT_FILE receives, per point, the
region (as a double) and the N_U entries of u (and, in a counting build, the half-space rows
the call tested).  With REPEAT > 0 it also times every call (``clock_gettime``, its own
overhead subtracted) over REPEAT passes, run back to back after an untimed warm-up, and prints
the ``median_ns p99_ns`` of the pass with the lowest median (the machine's load changes between
passes; the quietest pass is the code's own speed) and ``max_ns``, the slowest point's fastest
pass (its own path, without the interrupts a pass meets).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from controllers.codegen.build import compile_c
from controllers.errors import CompilerError

#: the drivers' clock (this one and :mod:`controllers.codegen.side_by_side`'s), in nanoseconds
NOW_NS = """static double now_ns(void)
{
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}
"""


def source(prefix: str) -> str:
    """The C source of the driver for the law ``prefix``: reads parameters, prints the first moves."""
    return _prelude(prefix) + _evaluate_all(prefix) + _timing(prefix) + _close()


def _prelude(P: str) -> str:
    """Includes, the counting build's counter, the clock and the sort's comparison."""
    return f"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{P}.h"
#ifdef HARNESS_COUNT
long harness_rows = 0;
#define N_OUT ({P}_N_U + 2)
#else
#define N_OUT ({P}_N_U + 1)
#endif
#define WARM 4096 /* untimed calls before the first timed pass */

{NOW_NS}
static int cmp(const void *a, const void *b)
{{
  const double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}}

"""


def _evaluate_all(P: str) -> str:
    """main's first part: read the parameters, evaluate each once, write regions and moves."""
    return f"""int main(int argc, char **argv)
{{
  FILE *f;
  long n, k, j, rep, best = 0, repeat = argc > 3 ? atol(argv[3]) : 0;
  double *theta, *out, *times, *fastest, t0, overhead, slowest = 0;
  {P}_real th[{P}_N_THETA], u[{P}_N_U];
  volatile double sink = 0;
  if (argc < 3) return 2;
  f = fopen(argv[1], "rb");
  if (!f) return 3;
  fseek(f, 0, SEEK_END);
  n = ftell(f) / (long)(sizeof(double) * {P}_N_THETA);
  fseek(f, 0, SEEK_SET);
  theta = malloc(sizeof(double) * (size_t)(n * {P}_N_THETA + 1));
  out = malloc(sizeof(double) * (size_t)(n * N_OUT + 1));
  times = malloc(sizeof(double) * (size_t)(n * (repeat > 0 ? repeat : 1) + 1));
  fastest = malloc(sizeof(double) * (size_t)(n + 1));
  if (!theta || !out || !times || !fastest || fread(theta, sizeof(double), (size_t)(n * {P}_N_THETA), f)
      != (size_t)(n * {P}_N_THETA)) return 4;
  fclose(f);
  for (k = 0; k < n; ++k) {{
    for (j = 0; j < {P}_N_THETA; ++j) th[j] = ({P}_real)theta[k * {P}_N_THETA + j];
#ifdef HARNESS_COUNT
    harness_rows = 0;
#endif
    out[k * N_OUT] = (double){P}_evaluate(th, u);
    for (j = 0; j < {P}_N_U; ++j) out[k * N_OUT + 1 + j] = (double)u[j];
#ifdef HARNESS_COUNT
    out[k * N_OUT + {P}_N_U + 1] = (double)harness_rows;
#endif
  }}
  f = fopen(argv[2], "wb");
  if (!f || fwrite(out, sizeof(double), (size_t)(n * N_OUT), f) != (size_t)(n * N_OUT))
    return 5;
  fclose(f);
"""


def _timing(P: str) -> str:
    """With REPEAT > 0: time every call over REPEAT passes; print median, p99 and max. The passes
    run back to back, after an untimed warm-up over the last WARM points, and are sorted only
    after the last one: sorting a pass (8 MB for 10^6 calls) evicts the law's tables, and the
    calls after it were measured cold (the tracking law's first calls of every pass took
    4-6 us, its slowest call elsewhere 2.5 us)."""
    return f"""  if (repeat > 0) {{
    for (k = 0; k < n; ++k) {{ t0 = now_ns(); times[k] = now_ns() - t0; }}
    qsort(times, (size_t)n, sizeof(double), cmp);
    overhead = times[n / 2];
    for (k = n > WARM ? n - WARM : 0; k < n; ++k) {{ /* the state a pass leaves the caches in */
      for (j = 0; j < {P}_N_THETA; ++j) th[j] = ({P}_real)theta[k * {P}_N_THETA + j];
      sink += {P}_evaluate(th, u);
    }}
    for (rep = 0; rep < repeat; ++rep) {{
      double *pass = times + rep * n;
      for (k = 0; k < n; ++k) {{
        for (j = 0; j < {P}_N_THETA; ++j) th[j] = ({P}_real)theta[k * {P}_N_THETA + j];
        t0 = now_ns();
        sink += {P}_evaluate(th, u);
        pass[k] = now_ns() - t0 - overhead;
        if (rep == 0 || pass[k] < fastest[k]) fastest[k] = pass[k];
      }}
    }}
    for (rep = 0; rep < repeat; ++rep) {{
      qsort(times + rep * n, (size_t)n, sizeof(double), cmp);
      if (times[rep * n + n / 2] < times[best * n + n / 2]) best = rep;
    }}
    for (k = 0; k < n; ++k) if (fastest[k] > slowest) slowest = fastest[k];
    printf("%.1f %.1f %.1f\\n", times[best * n + n / 2], times[best * n + (long)(0.99 * (double)n)], slowest);
  }}
"""


def _close() -> str:
    return """  free(fastest);
  free(theta);
  free(out);
  free(times);
  return sink < -1e300;
}
"""


def build(prefix: str, law_source: str | Path, folder: str | Path, *, sanitize: bool = False,
          name: str | None = None, count: bool = False) -> Path:
    """Compile the driver with the generated law in ``folder`` (its header beside the source);
    ``count``: the instrumented build, which also reports the rows each call tested."""
    from controllers.codegen.build import SANITIZE, STRICT

    folder = Path(folder)
    driver = folder / f"{prefix}_driver.c"
    driver.write_text(source(prefix))
    exe = folder / (name or f"{prefix}_driver{'_asan' if sanitize else ''}{'_count' if count else ''}")
    flags = STRICT + (SANITIZE if sanitize else ())
    extra: tuple[str, ...] = (f"-I{folder}",)
    if count:
        hook = folder / "harness_count.h"
        hook.write_text(f"extern long harness_rows;\n#define {prefix}_COUNT_ROW() (++harness_rows)\n")
        extra += ("-DHARNESS_COUNT", "-include", str(hook))
    return compile_c([driver, law_source], exe, shared=False, flags=flags, extra=extra)


def run(exe: str | Path, thetas: np.ndarray, n_u: int, folder: str | Path, repeat: int = 0,
        env: dict | None = None, count: bool = False):
    """(regions, u, timing or None, stderr) of the driver over ``thetas``; timing is (median_ns,
    p99_ns, max_ns); with ``count`` (a counting build) also the rows each call tested, last."""
    import subprocess

    folder = Path(folder)
    inp, out = folder / "theta.bin", folder / "out.bin"
    np.ascontiguousarray(thetas, dtype=np.float64).tofile(inp)
    proc = subprocess.run([str(exe), str(inp), str(out), str(repeat)], capture_output=True, text=True,
                          env=env, timeout=600)
    if proc.returncode != 0:
        raise CompilerError(f"{exe} exited {proc.returncode}: {proc.stderr[-3000:]}")
    res = np.fromfile(out, dtype=np.float64).reshape(-1, n_u + 1 + bool(count))
    timing = tuple(float(v) for v in proc.stdout.split()) if repeat else None
    if count:
        return res[:, 0].astype(int), res[:, 1:-1], timing, proc.stderr, res[:, -1].astype(int)
    return res[:, 0].astype(int), res[:, 1:], timing, proc.stderr
