"""Deploy the helicopter's explicit MPC as C: the law (``controllers.codegen``) and a controller
step around it that a 500 Hz control loop calls as it is.

    void PREFIX_init(PREFIX_ctrl *c, const PREFIX_real angles[3], const PREFIX_real rates[3]);
    int  PREFIX_step(PREFIX_ctrl *c, const PREFIX_real angles[3], const PREFIX_real ref[3],
                     PREFIX_real volts[2]);

``angles`` are the encoder readings [eps, p, lambda] (rad) at every sample.  The offset-free
laws run their Kalman filter at every sample (state and disturbance from the angles alone,
``heli_twin.mpc_problems.observer``); the paper's laws estimate the rates with the rig's derivative
filter (Quanser's 20 Hz, zeta 0.9 second-order filter, discretized exactly at the sample period,
as ``heli_twin.sensors`` does).  The step evaluates the law every ``PREFIX_CTRL_EVERY`` samples
(the design period; zero-order hold in between), keeps u(k-1), applies the thrust-projection
map of ``heli_twin.compensation`` at every sample when the law has it (libm's cos: the law
itself needs no libm), and returns the motor voltages V_op + u saturated at +-v_max.
``ref`` = [eps_ref, p_ref, lambda_ref] (rad) is read by the tracking law (NULL for
regulation).  All state lives in the caller's ``PREFIX_ctrl``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from controllers.codegen import CCode, generate
from controllers.codegen.c_law import c_literal, check_prefix, check_real
from controllers.errors import InvalidInputError, unknown_name
from heli_twin.params import HeliParams
from heli_twin.scenarios import SCENARIOS
from heli_twin.sensors import DerivativeFilter

if TYPE_CHECKING:  # the command line imports LAWS and REDUCTIONS: no solver stack at start-up
    from controllers.mpqp import FirstMoveLaw

LAWS = ("regulation", "tracking")  #: the laws that can be exported (by the scenario that uses them)
REDUCTIONS = ("none", "clip", "merge", "clip+merge")


@dataclass
class Export:
    """What :func:`export` wrote: the two files and the figures of the generated law."""

    header: Path
    source: Path
    code: CCode
    law: FirstMoveLaw
    controller: object


def first_move_law(controller, reduce: str = "none") -> tuple[FirstMoveLaw, object]:
    """The ExplicitMPC's first-move law (reduced as asked) and a search tree over it."""
    from controllers.mpqp import FirstMoveLaw, SearchTree, clip_law, merge_law

    if reduce not in REDUCTIONS:
        raise unknown_name("reduction", reduce, REDUCTIONS)
    law = FirstMoveLaw.from_solution(controller.solution, controller.m)
    if reduce == "none":
        return law, controller.tree  # same regions: the Python tree serves as it is
    if "clip" in reduce:
        law = clip_law(law)
    if "merge" in reduce:
        law = merge_law(law)
    return law, SearchTree.build(law, m=law.m)


def export(name: str, out_dir: str | Path, *, prefix: str | None = None, real: str = "double",
           reduce: str = "none", rig: HeliParams | None = None, design: HeliParams | None = None,
           mpc_design=None) -> Export:
    """Write ``PREFIX.h`` and ``PREFIX.c`` for the ``regulation`` or ``tracking`` law.

    The law is the one the closed loop runs on ``rig`` (default ``lab``: the real rig's lag and
    encoders), designed on ``design`` (default the rig's own parameters, as ``run`` designs);
    the controller step uses the rig's sample rate (and, for a law without observer, its
    derivative filter) and the design model's quiescent voltage.  ``mpc_design``: the law's
    design choices (a :class:`heli_twin.baselines.MPCDesign`; default the project's).
    """
    from heli_twin import baselines

    if name not in LAWS:
        raise unknown_name("law", name, LAWS)
    prefix = check_prefix(prefix or f"empc_{name}")  # bad names fail before the law is built
    real = check_real(real)
    scenario = SCENARIOS.get(name)
    rig = rig or HeliParams.profile("lab")
    model = baselines.design_params(scenario, design or rig)
    ctrl = baselines.make("empc", scenario, params=model, design=mpc_design)
    law, tree = first_move_law(ctrl, reduce)
    code = generate(law, tree, prefix=prefix, real=real)
    extra_h, extra_c = step_code(prefix, real, rig, ctrl, model.v_op)
    h, c = code.write(out_dir, extra_h, extra_c)
    return Export(h, c, code, law, ctrl)


def step_code(prefix: str, real: str, params: HeliParams, ctrl, v_op: float) -> tuple[str, str]:
    """(header, source) text of the controller step for ``ctrl`` (an ExplicitMPC) on a rig with
    ``params``' sample rate and derivative filter; ``v_op`` the design model's quiescent voltage.
    A law with an observer gets the Kalman filter instead of the derivative filter."""
    if ctrl.observer is not None:
        return _observer_step(prefix, real, params, ctrl, v_op)
    return _filter_step(prefix, real, params, ctrl, v_op)


def _common_header(P: str, params: HeliParams, every: int, v_op: float) -> str:
    ts = params.sample_period_s
    return f"""
/* --- the controller step of the helicopter (heli_twin.deploy) ----------------------------- */
#define {P}_SAMPLE_S {c_literal(ts, "double")} /* sample period [s] ({params.sample_rate_hz:g} Hz) */
#define {P}_CTRL_EVERY {every} /* samples per law evaluation (the design period, zero-order hold) */
#define {P}_V_OP {c_literal(v_op, "double")} /* quiescent voltage per motor of the design model [V] */
#define {P}_V_MAX {c_literal(params.v_max, "double")} /* amplifier saturation [V] */
"""


def _every(ctrl, params: HeliParams) -> int:
    """Samples per law evaluation: the law's own period (its design's Ts)."""
    if ctrl.period_s is None:
        raise InvalidInputError("the law states no period (period_s None): build it with its design's "
                                "period, as baselines.make does")
    return params.samples_per_period(ctrl.period_s, "the controller period")


def _array(name: str, ctype: str, values, real: str) -> str:
    """A static const array of ``ctype`` (literals exact for ``real`` = "double" or "float")."""
    values = list(values)
    body = ", ".join(c_literal(v, real) for v in values)
    return f"static const {ctype} {name}[{len(values)}] = {{{body}}};"


def _volts(P: str, compensate: bool) -> str:
    """C statements: volts from c->u (and, with the thrust-projection map, the angles)."""
    head = ""
    if compensate:
        head = f"""{{ /* thrust-projection map (heli_twin.compensation) */
    const double lift = 2.0 * {P}_V_OP, col = (double)c->u[0] + (double)c->u[1];
    double p = (double)angles[1];
    p = p > {P}_MAX_PITCH ? {P}_MAX_PITCH : (p < -{P}_MAX_PITCH ? -{P}_MAX_PITCH : p);
    extra = 0.5 * ((lift * cos((double)angles[0]) + col) / cos(p) - lift - col);
  }}
  """
    return head + f"""for (i = 0; i < 2; ++i) {{
    const {P}_real v = ({P}_real)({P}_V_OP + (double)c->u[i] + extra);
    volts[i] = v > {P}_V_MAX ? ({P}_real){P}_V_MAX : (v < -{P}_V_MAX ? -({P}_real){P}_V_MAX : v);
  }}"""


def _observer_theta(P: str, layout, n_state: int) -> str:
    """C statements filling theta from the estimate c->a, u(k-1), the reference (with a preview:
    the reference of the coming stages, or their least-squares line with the weights ``ramp``)
    and d^, clamped into the law's box."""
    parts, off = [], 0
    for name, size in layout:
        if name == "x":
            parts.append(f"for (i = 0; i < {size}; ++i) theta[{off} + i] = c->a[i];")
        elif name == "u_prev":
            parts.append(f"theta[{off}] = c->u[0];\n    theta[{off + 1}] = c->u[1];")
        elif name == "ref":
            parts.append(f"theta[{off}] = ref[0];\n    theta[{off + 1}] = ref[2];")
        elif name == "preview":  # eps and lambda of each previewed stage
            parts.append(f"for (i = 0; i < {size // 2}; ++i) {{\n      theta[{off} + 2 * i] = ref[3 * i];\n"
                         f"      theta[{off} + 2 * i + 1] = ref[3 * i + 2];\n    }}")
        elif name == "ramp":  # (r_0, slope) = the least-squares line through the horizon's set points
            parts.append(f"for (j = 0; j < 2; ++j) {{\n      theta[{off} + j] = theta[{off + 2} + j] = 0;\n"
                         f"      for (i = 0; i < {P}_N_PREVIEW; ++i) {{\n"
                         f"        theta[{off} + j] += {P}_ramp[i] * ref[3 * i + 2 * j];\n"
                         f"        theta[{off + 2} + j] += {P}_ramp[{P}_N_PREVIEW + i] * "
                         f"ref[3 * i + 2 * j];\n"
                         f"      }}\n    }}")
        elif name == "d":
            parts.append(f"for (i = 0; i < {size}; ++i) theta[{off} + i] = c->a[{n_state} + i];")
        off += size
    return "\n    ".join(parts + [_clamp_theta(P)])


def _clamp_theta(P: str) -> str:
    """C statements: theta clamped into the law's box, as the Python law reads it (the law and
    u = Cu_z theta + v see the same theta)."""
    return f"""for (i = 0; i < {P}_N_THETA; ++i) {{
      const {P}_real v = theta[i];
      theta[i] = v < {P}_box_lo[i] ? {P}_box_lo[i] : (v > {P}_box_hi[i] ? {P}_box_hi[i] : v);
    }}"""


def _observer_step(prefix: str, real: str, params: HeliParams, ctrl, v_op: float) -> tuple[str, str]:
    """The step of an offset-free law: the Kalman filter at every sample, the law every
    CTRL_EVERY samples on theta = [x^, (u(k-1)), (eps_ref, lambda_ref), d^] clamped into the box,
    u = Cu_z theta + v."""
    return (_observer_header(prefix, params, ctrl, v_op),
            _observer_source(prefix, real, ctrl, getattr(ctrl, "input_map", None) is not None))


def _observer_header(P: str, params: HeliParams, ctrl, v_op: float) -> str:
    """The step's declarations: the caller-owned state (the estimate and the held input)."""
    obs = ctrl.observer
    na = obs.na
    sizes = dict(ctrl.layout)
    reads = "eps and lambda are read" if "ref" in sizes else "unused, may be NULL"
    if ctrl.preview_steps:
        reads = (f"{P}_N_PREVIEW rows, the reference at t + k Ts for k = 1..{P}_N_PREVIEW, Ts the law's "
                 "period; eps and lambda are read, at the samples where the law is evaluated")
    preview = (f"#define {P}_N_PREVIEW {ctrl.preview_steps} /* previewed stages of the reference */\n"
               if ctrl.preview_steps else "")
    return _common_header(P, params, _every(ctrl, params), v_op) + preview + f"""\
#define {P}_N_EST {na} /* observer [x^, d^{', h^' if obs.nw else ''}]: {obs.n} states, {obs.nd} disturbances{
    f', {obs.nw} hidden states of the disturbance model' if obs.nw else ''} */

typedef struct {{
  {P}_real a[{na}];   /* Kalman filter estimate [x^, d^, ...] after the last sample */
  {P}_real u[2];      /* input held since the last law evaluation, relative to V_op [V]; u(k-1) */
  long k;             /* samples since PREFIX_init */
  int region;         /* region of the last evaluation (-1: outside, nearest region's law) */
}} {P}_ctrl;

/* Reset.  The observer starts at the first sample's angles, at rest with no disturbance
   (angles and rates are not read: NULL is fine). */
void {P}_init({P}_ctrl *c, const {P}_real angles[3], const {P}_real rates[3]);

/* One sample: encoder angles [eps, p, lambda] (rad) and the reference [eps, p, lambda] (rad;
   {reads}) in, motor voltages [V_f, V_b] out.
   Returns the region of the last law evaluation (-1: theta in no region, the nearest
   region's law was applied). */
int {P}_step({P}_ctrl *c, const {P}_real angles[3], {_ref_param(P, ctrl)}, {P}_real volts[2]);
"""


def _ref_param(P: str, ctrl) -> str:
    """The step's reference parameter: the reference now, or of the previewed stages."""
    return f"const {P}_real ref[3 * {P}_N_PREVIEW]" if ctrl.preview_steps else f"const {P}_real ref[3]"


def _kalman_code(P: str, na: int) -> str:
    """The filter's sample: the first one sets the estimate at the measured angles, every later
    one is a <- Phi a + Gamma u + L y."""
    return f"""if (c->k == 0) {{ /* the first sample: at rest at the measured angles */
    for (i = 0; i < 3; ++i) c->a[i] = angles[i];
  }} else {{ /* a <- Phi a + Gamma u + L y: the Kalman filter */
    {P}_real next[{na}];
    for (i = 0; i < {na}; ++i) {{
      {P}_real s = 0;
      for (j = 0; j < {na}; ++j) s += {P}_phi[i * {na} + j] * c->a[j];
      s += {P}_gamma[i * 2] * c->u[0] + {P}_gamma[i * 2 + 1] * c->u[1];
      for (j = 0; j < 3; ++j) s += {P}_gain[i * 3 + j] * angles[j];
      next[i] = s;
    }}
    for (i = 0; i < {na}; ++i) c->a[i] = next[i];
  }}"""


def _observer_source(P: str, real: str, ctrl, compensate: bool) -> str:
    """The step's data (filter matrices, Cu_z, the disturbance box) and its two functions."""
    import numpy as np

    from heli_twin.compensation import MAX_PITCH_RAD

    obs = ctrl.observer
    na = obs.na
    theta = _observer_theta(P, ctrl.layout, obs.n)
    cu = np.asarray(ctrl.spec.Cu_theta)
    ramp = ""
    if "ramp" in dict(ctrl.layout):
        from controllers.mpc import ramp_weights

        ramp = _array(f"{P}_ramp", f"{P}_real", np.concatenate(ramp_weights(ctrl.spec.N)), real)
    return f"""
/* --- the controller step of the helicopter (heli_twin.deploy) ----------------------------- */
#include <math.h>
#define {P}_MAX_PITCH {c_literal(MAX_PITCH_RAD, "double")}
{_array(f"{P}_phi", f"{P}_real", obs.Phi.ravel(), real)}
{_array(f"{P}_gamma", f"{P}_real", obs.Gamma.ravel(), real)}
{_array(f"{P}_gain", f"{P}_real", obs.L.ravel(), real)}
{_array(f"{P}_cu", f"{P}_real", cu.ravel(), real)}
{ramp}

void {P}_init({P}_ctrl *c, const {P}_real angles[3], const {P}_real rates[3])
{{
  int i;
  (void)angles;
  (void)rates;
  for (i = 0; i < {na}; ++i) c->a[i] = 0;
  c->u[0] = c->u[1] = 0;
  c->k = 0;
  c->region = 0;
}}

int {P}_step({P}_ctrl *c, const {P}_real angles[3], {_ref_param(P, ctrl)}, {P}_real volts[2])
{{
  int i, j;
  double extra = 0.0;
  {_kalman_code(P, na)}
  if (c->k % {P}_CTRL_EVERY == 0) {{
    {P}_real theta[{P}_N_THETA], v[{P}_N_U];
    {theta}
    c->region = {P}_evaluate(theta, v);
    for (i = 0; i < 2; ++i) {{ /* u = Cu_z theta + v */
      {P}_real s = v[i];
      for (j = 0; j < {P}_N_THETA; ++j) s += {P}_cu[i * {P}_N_THETA + j] * theta[j];
      c->u[i] = s;
    }}
  }}
  ++c->k;
  {_volts(P, compensate)}
  {"(void)ref;" if not ctrl.ny else ""}
  return c->region;
}}
"""


def _filter_step(prefix: str, real: str, params: HeliParams, ctrl, v_op: float) -> tuple[str, str]:
    """The step of a law without observer: the rig's derivative filter for the rates."""
    P = prefix
    ts = params.sample_period_s
    filt = DerivativeFilter(params.deriv_cutoff_hz, params.deriv_zeta, ts, n=1)
    a, b = filt.matrices
    tracking = ctrl.tracking
    compensate = getattr(ctrl, "input_map", None) is not None
    header = _common_header(P, params, _every(ctrl, params), v_op) + f"""
typedef struct {{
  {P}_real z[3][2];   /* derivative filter state per axis: [filtered angle, rate] */
  {P}_real u[2];      /* input held since the last law evaluation, relative to V_op [V]; u(k-1) */
  long k;             /* samples since PREFIX_init */
  int region;         /* region of the last evaluation (-1: outside, nearest region's law) */
}} {P}_ctrl;

/* Start at encoder angles [eps, p, lambda] (rad) moving at rates (rad/s; NULL: at rest). */
void {P}_init({P}_ctrl *c, const {P}_real angles[3], const {P}_real rates[3]);

/* One sample: encoder angles (rad) and the reference [eps, p, lambda] (rad; {'read' if tracking
    else 'unused, may be NULL'}) in, motor voltages [V_f, V_b] out.  Returns the region of the
   last law evaluation (-1: theta in no region, the nearest region's law was applied). */
int {P}_step({P}_ctrl *c, const {P}_real angles[3], const {P}_real ref[3], {P}_real volts[2]);
"""
    theta = "for (i = 0; i < 3; ++i) {\n      theta[i] = angles[i];\n      theta[3 + i] = c->z[i][1];\n    }"
    if tracking:
        theta += ("\n    theta[6] = c->u[0];\n    theta[7] = c->u[1];"
                  "\n    for (i = 0; i < 3; ++i) theta[8 + i] = ref[i];")
    theta += "\n    " + _clamp_theta(P)
    apply = ("c->u[0] = theta[6] + du[0]; c->u[1] = theta[7] + du[1];" if tracking
             else "c->u[0] = du[0]; c->u[1] = du[1];")
    from heli_twin.compensation import MAX_PITCH_RAD

    source = f"""
/* --- the controller step of the helicopter (heli_twin.deploy) ----------------------------- */
#include <math.h>
#define {P}_MAX_PITCH {c_literal(MAX_PITCH_RAD, "double")}
static const {P}_real {P}_filt_a[4] = {{{", ".join(c_literal(v, real) for v in a.ravel())}}};
static const {P}_real {P}_filt_b[2] = {{{", ".join(c_literal(v, real) for v in b.ravel())}}};

void {P}_init({P}_ctrl *c, const {P}_real angles[3], const {P}_real rates[3])
{{
  int i;
  for (i = 0; i < 3; ++i) {{
    c->z[i][0] = angles[i];
    c->z[i][1] = rates ? rates[i] : 0;
  }}
  c->u[0] = c->u[1] = 0;
  c->k = 0;
  c->region = 0;
}}

int {P}_step({P}_ctrl *c, const {P}_real angles[3], const {P}_real ref[3], {P}_real volts[2])
{{
  int i;
  double extra = 0.0;
  for (i = 0; i < 3; ++i) {{ /* z <- A z + b y: the rig's derivative filter */
    const {P}_real z0 = c->z[i][0], z1 = c->z[i][1];
    c->z[i][0] = {P}_filt_a[0] * z0 + {P}_filt_a[1] * z1 + {P}_filt_b[0] * angles[i];
    c->z[i][1] = {P}_filt_a[2] * z0 + {P}_filt_a[3] * z1 + {P}_filt_b[1] * angles[i];
  }}
  if (c->k % {P}_CTRL_EVERY == 0) {{
    {P}_real theta[{P}_N_THETA], du[{P}_N_U];
    {theta}
    c->region = {P}_evaluate(theta, du);
    {apply}
  }}
  ++c->k;
  {_volts(P, compensate)}
  {"(void)ref;" if not tracking else ""}
  return c->region;
}}
"""
    return header, source
