"""Deploy the helicopter's explicit MPC as C: the law (``controllers.codegen``) and a controller
step around it that a 500 Hz control loop calls as it is.

    void PREFIX_init(PREFIX_ctrl *c, const PREFIX_real angles[3], const PREFIX_real rates[3]);
    int  PREFIX_step(PREFIX_ctrl *c, const PREFIX_real angles[3], const PREFIX_real ref[3],
                     PREFIX_real volts[2]);

``angles`` are the encoder readings [eps, p, lambda] (rad) at every sample; the step estimates
the rates with the rig's derivative filter (Quanser's 20 Hz, zeta 0.9 second-order filter,
discretized exactly at the sample period, as ``heli_twin.sensors`` does), evaluates the law
every ``PREFIX_CTRL_EVERY`` samples (the design period; zero-order hold in between), keeps
u(k-1) for the Delta-u tracking law, and returns the motor voltages V_op + u saturated at
+-v_max.  ``ref`` = [eps_ref, p_ref, lambda_ref] (rad) is read by the tracking law (NULL for
regulation).  All state lives in the caller's ``PREFIX_ctrl``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from controllers.codegen import CCode, generate
from controllers.codegen.c_law import c_literal
from controllers.errors import unknown_name
from heli_twin import design
from heli_twin.params import HeliParams
from heli_twin.scenarios import SCENARIOS
from heli_twin.sensors import DerivativeFilter

if TYPE_CHECKING:  # the command line imports LAWS and REDUCTIONS: no solver stack at start-up
    from controllers.mpqp.firstmove import FirstMoveLaw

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
    from controllers.mpqp.firstmove import FirstMoveLaw
    from controllers.mpqp.tree import SearchTree

    if reduce not in REDUCTIONS:
        raise unknown_name("reduction", reduce, REDUCTIONS)
    law = FirstMoveLaw.from_solution(controller.solution, controller.m)
    if reduce == "none":
        return law, controller.tree  # same regions: the Python tree serves as it is
    if "clip" in reduce:
        law = law.clip()
    if "merge" in reduce:
        law = law.merge()
    return law, SearchTree.build(law, m=law.m)


def export(name: str, out_dir: str | Path, *, prefix: str | None = None, real: str = "double",
           reduce: str = "none", rig: HeliParams | None = None, design: HeliParams | None = None) -> Export:
    """Write ``PREFIX.h`` and ``PREFIX.c`` for the ``regulation`` or ``tracking`` law.

    The law is the one the closed loop runs (designed on ``design``, default the paper's model);
    the controller step uses ``rig``'s sample rate and derivative filter (default ``lab``: the
    real rig's encoders) and the design model's quiescent voltage.
    """
    from heli_twin import baselines

    if name not in LAWS:
        raise unknown_name("law", name, LAWS)
    scenario = SCENARIOS.get(name)
    model = baselines.design_params(scenario, design)
    ctrl = baselines.make("empc", scenario, params=model)
    law, tree = first_move_law(ctrl, reduce)
    prefix = prefix or f"empc_{name}"
    code = generate(law, tree, prefix=prefix, real=real)
    extra_h, extra_c = step_code(prefix, real, rig or HeliParams.profile("lab"), ctrl, model.v_op)
    h, c = code.write(out_dir, extra_h, extra_c)
    return Export(h, c, code, law, ctrl)


def step_code(prefix: str, real: str, params: HeliParams, ctrl, v_op: float) -> tuple[str, str]:
    """(header, source) text of the controller step for ``ctrl`` (an ExplicitMPC) on a rig with
    ``params``' sample rate and derivative filter; ``v_op`` the design model's quiescent voltage."""
    P = prefix
    ts = 1.0 / params.sample_rate_hz
    every = int(round(design.TS / ts)) if ctrl.period_s is None else int(round(ctrl.period_s / ts))
    filt = DerivativeFilter(params.deriv_cutoff_hz, params.deriv_zeta, ts, n=1)
    a, b = filt.matrices
    tracking = ctrl.tracking
    header = f"""
/* --- the controller step of the helicopter (heli_twin.deploy) ----------------------------- */
#define {P}_SAMPLE_S {c_literal(ts, "double")} /* sample period [s] ({params.sample_rate_hz:g} Hz) */
#define {P}_CTRL_EVERY {every} /* samples per law evaluation (the design period, zero-order hold) */
#define {P}_V_OP {c_literal(v_op, "double")} /* quiescent voltage per motor of the design model [V] */
#define {P}_V_MAX {c_literal(params.v_max, "double")} /* amplifier saturation [V] */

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
    apply = ("c->u[0] += du[0]; c->u[1] += du[1];" if tracking else "c->u[0] = du[0]; c->u[1] = du[1];")
    source = f"""
/* --- the controller step of the helicopter (heli_twin.deploy) ----------------------------- */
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
  for (i = 0; i < 2; ++i) {{
    const {P}_real v = ({P}_real){P}_V_OP + c->u[i];
    volts[i] = v > {P}_V_MAX ? ({P}_real){P}_V_MAX : (v < -{P}_V_MAX ? -({P}_real){P}_V_MAX : v);
  }}
  {"(void)ref;" if not tracking else ""}
  return c->region;
}}
"""
    return header, source
