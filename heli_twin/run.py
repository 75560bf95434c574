"""Command line: ``python -m heli_twin.run SUBCOMMAND ...``.

  fidelity                      physics-fidelity table (twin vs analytic model)
  SCENARIO [options]            one experiment: plot, metrics, video
  all                           every scenario with the controllers marked for it, on the twin,
                                and renders/index.html, the page that shows them
  list [--markdown]             the registered scenarios, controllers, plants and GL backends
  export regulation|tracking    the explicit law and its controller step as C99 (NAME.h, NAME.c)
  partition regulation|tracking --dims NAME,NAME
                                a 2-D slice of the law's partition (PNG)
  campaign robustness|design    what-if campaigns on Dask (results.csv/.parquet, summary, figures)
  excite [--simulate]           the identification experiment (schedule, step) and its rehearsal
  identify LOG                  the rig's parameters from a log: rig.json for --params

Every command with --profile also takes --params rig.json: the twin and the laws of that rig.

Errors are one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
import time
import warnings
from pathlib import Path

from controllers.errors import ControlError, InvalidInputError
from heli_twin import design_cli
from heli_twin.baselines import CONTROLLERS
from heli_twin.gl import BACKENDS
from heli_twin.params import PROFILES
from heli_twin.plants import PLANTS
from heli_twin.scenarios import SCENARIOS

log = logging.getLogger("heli_twin.run")
RENDERS = Path("renders")


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors as one line and exits 2, without the usage dump."""

    def error(self, message: str):
        raise _UsageError(message)


PARAMS_HELP = ("a rig file (heli-twin identify writes one; or a JSON object of HeliParams fields over "
               "--profile): the twin is built from it and every law designed on it")


def add_rig(p: argparse.ArgumentParser, default: str | None = "paper", help: str | None = None) -> None:
    """``--profile`` and ``--params FILE``: the rig of a command (:func:`rig_of`)."""
    p.add_argument("--profile", choices=sorted(PROFILES), default=default, help=help)
    p.add_argument("--params", default=None, metavar="FILE", help=PARAMS_HELP)


def rig_of(args, default: str = "paper"):
    """The HeliParams a command runs on: ``--params FILE`` (over ``--profile``) or the profile."""
    from heli_twin import params

    return params.rig_of(args.profile or default, getattr(args, "params", None))


def rig_label(args) -> str:
    """How a command's rig is named in titles: the profile, or the rig file."""
    return Path(args.params).name if getattr(args, "params", None) else args.profile


def _common(p: argparse.ArgumentParser) -> None:
    add_rig(p)
    p.add_argument("--no-video", action="store_true", help="skip the MP4")
    p.add_argument("--gl", choices=BACKENDS.names(), default=None, help="offscreen OpenGL backend")
    p.add_argument("--fps", type=int, default=30, help="video frames per second (default 30)")
    p.add_argument("--size", default="640x480", help="video size WIDTHxHEIGHT (default 640x480)")
    p.add_argument("--camera", choices=("fixed", "follow", "top"), default="fixed",
                   help="fixed frames the whole rig; follow turns with the travel axis")
    p.add_argument("--gif", action="store_true", help="write GIF instead of MP4")
    p.add_argument("--every-sample", action="store_true",
                   help="evaluate the MPC law at the 500 Hz sample rate instead of holding it 0.5 s")
    p.add_argument("--out", default=str(RENDERS), help="output folder (default renders/)")
    design_cli.add_arguments(p)


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser (its choices come from the registries)."""
    parser = _Parser(prog="python -m heli_twin.run", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log progress (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND", parser_class=_Parser)
    fid = sub.add_parser("fidelity", help="physics-fidelity table of the twin")
    add_rig(fid)
    for name, sc in SCENARIOS.items():
        p = sub.add_parser(name, help=sc.description)
        p.add_argument("--controller", choices=CONTROLLERS.names(), default="empc")
        p.add_argument("--plant", choices=PLANTS.names(), default="twin")
        p.add_argument("--duration", type=float, default=None, help="simulated seconds")
        p.add_argument("--json", default=None, help="write the metrics here")
        p.add_argument("--plot", default=None, help="write the figure here (PNG)")
        _common(p)
    allp = sub.add_parser("all", help="every scenario with the controllers marked for it, on the twin")
    allp.add_argument("--plant", choices=PLANTS.names(), default="twin")
    allp.add_argument("--side-by-side", action="store_true",
                      help="also write <scenario>_empc_vs_pid.mp4 with both controllers side by side")
    allp.add_argument("--workers", type=int, default=None,
                      help="Dask worker processes for the runs and videos (default one per core)")
    allp.add_argument("--scenarios", default=None, metavar="A,B",
                      help="only these scenarios (default every one)")
    allp.add_argument("--duration", type=float, default=None,
                      help="simulated seconds of every run (default each scenario's own)")
    _common(allp)
    lst = sub.add_parser("list", help="the registered scenarios, controllers, plants and GL backends")
    lst.add_argument("--markdown", action="store_true", help="as the README's Markdown tables")
    from heli_twin.deploy import LAWS, REDUCTIONS

    exp = sub.add_parser("export", help="the explicit law and its controller step as C99")
    exp.add_argument("law", choices=LAWS)
    exp.add_argument("--out", default=str(RENDERS / "export"), help="output folder (default renders/export)")
    exp.add_argument("--float", action="store_true", help="float data and arithmetic (default double)")
    exp.add_argument("--prefix", default=None, help="C name prefix and file name (default empc_LAW)")
    exp.add_argument("--reduce", choices=REDUCTIONS, default="none",
                     help="complexity reduction: clip saturated regions, merge equal-law regions")
    add_rig(exp, "lab", "the rig the law is designed on and whose sample rate and derivative filter the "
                        "step uses (default lab)")
    design_cli.add_arguments(exp)
    part = sub.add_parser("partition", help="a 2-D slice of an explicit law's partition (PNG)")
    part.add_argument("law", choices=LAWS)
    part.add_argument("--dims", required=True, help="two parameter names, e.g. eps,lambda")
    part.add_argument("--at", action="append", metavar="NAME=VALUE",
                      help="fix a parameter of the slice (deg, deg/s or V); default the box centre")
    part.add_argument("--out", default=None, help="PNG path (default renders/partition_LAW_X_Y.png)")
    add_rig(part, "paper", "the rig the law is designed on (default paper)")
    from heli_twin.campaigns.cli import add_parser as add_campaign
    from heli_twin.identify.cli import add_parsers as add_identify

    add_campaign(sub)
    add_identify(sub, add_rig)
    return parser


def _periods(entry, params) -> str:
    """A controller's period [s] as the list shows it: tracking / holding a set point where they differ."""
    track, hold = entry.period_s(params), entry.period_s(params, tracking=False)
    return f"{track:g}" if track == hold else f"{track:g} / {hold:g}"


def registry_tables(markdown: bool = False) -> str:
    """The registries as tables (the README's are this text with --markdown)."""
    from heli_twin.params import HeliParams

    paper = HeliParams.profile("paper")
    tables: list[tuple[str, tuple[str, ...], list[tuple[str, ...]]]] = [
        ("scenario", ("duration [s]", "description"),
         [(n, f"{sc.duration_s:g}", sc.description) for n, sc in SCENARIOS.items()]),
        ("controller", ("period [s]", "in `all`", "description"),
         [(n, _periods(e, paper), "yes" if e.in_all else "no", e.description)
          for n, e in CONTROLLERS.items()]),
        ("plant", ("description",), [(n, e.description) for n, e in PLANTS.items()]),
        ("GL backend", ("library", "install"), [(n, b.library, b.install) for n, b in BACKENDS.items()]),
    ]
    out = []
    for kind, cols, rows in tables:
        head = (kind, *cols)
        if markdown:
            out.append("| " + " | ".join(head) + " |")
            out.append("|" + "---|" * len(head))
            out += ["| " + " | ".join(f"`{r[0]}`" if i == 0 else r[i] for i in range(len(r))) + " |"
                    for r in rows]
        else:
            width = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
            out.append("  ".join(str(h).ljust(w) for h, w in zip(head, width)))
            out += ["  ".join(str(x).ljust(w) for x, w in zip(r, width)) for r in rows]
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def _writable(path: str | Path, what: str) -> Path:
    """Fail before any simulation when ``path`` cannot be written."""
    path = Path(path)
    parent = path.parent if path.suffix else path
    try:
        parent.mkdir(parents=True, exist_ok=True)
        probe = parent / f".write-test-{os.getpid()}"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise InvalidInputError(f"cannot write the {what} to {path}: {exc.strerror or exc}") from None
    return path


def _run_with(scenario_name: str, controller: str, plant: str, rig, duration, every_sample: bool,
              label: str | None = None, design=None):
    """(the trajectory, the controller) of one run on the rig ``rig`` (a HeliParams), its
    controller designed on the same rig (the MPC laws with ``design``, an MPCDesign; default the
    project's)."""
    from heli_twin import baselines, loop

    sc = SCENARIOS.get(scenario_name)
    # the design model is the rig's own (its lag and damping when it has them)
    ctrl = baselines.make(controller, sc, params=rig, every_sample=every_sample, design=design)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # counted in outside_count instead
        traj = loop.run(sc, ctrl, plant=plant, profile=rig, duration_s=duration, controller_name=controller)
    if label is not None:
        traj.meta["profile"] = label
    return traj, ctrl


def _video_options(args) -> dict:
    """fps, size and camera from the command line, checked before any simulation."""
    try:
        width, height = (int(v) for v in str(args.size).lower().split("x"))
    except ValueError:
        raise InvalidInputError(f"--size must be WIDTHxHEIGHT, e.g. 640x480, got {args.size!r}") from None
    if width < 16 or height < 16 or width > 4096 or height > 4096:
        raise InvalidInputError(f"--size must be between 16x16 and 4096x4096, got {args.size!r}")
    if args.fps <= 0 or args.fps > 240:
        raise InvalidInputError(f"--fps must be between 1 and 240, got {args.fps}")
    return {"fps": args.fps, "width": width, "height": height, "camera": args.camera, "backend": args.gl}


def _video(traj, path: Path, opts: dict, poster: Path | None = None, other=None) -> Path | None:
    from heli_twin import render

    frame = None
    if poster is not None:
        at = traj.scenario.poster_time_s
        frame = int((at if at < traj.duration_s else traj.duration_s / 2) * opts["fps"])
    return render.video(traj, path, poster=poster, poster_frame=frame, side_by_side=other, **opts)


def _prepare_outputs(args) -> tuple[Path, dict, str]:
    """Output folder, video options and extension, all checked before any simulation."""
    out = _writable(args.out, "outputs")
    opts = _video_options(args)
    if not args.no_video:
        from heli_twin import gl  # imports no mujoco: --gl can still take effect

        gl.choose(args.gl)
    return out, opts, ".gif" if args.gif else ".mp4"


def _experiment(args) -> int:
    from heli_twin.plots import plot_comparison

    _duration(args.duration)
    design = _checked_design(args, [args.command], rig_of(args), single=True)[args.command]
    out, opts, ext = _prepare_outputs(args)
    plot_path = _writable(args.plot or out / f"{args.command}_{args.controller}.png", "plot")
    json_path = _writable(args.json, "metrics") if args.json else None
    traj, _ = _run_with(args.command, args.controller, args.plant, rig_of(args), args.duration,
                        args.every_sample, rig_label(args), design)
    metrics = traj.metrics()
    plot_comparison({f"{args.controller.upper()} ({args.plant}, {rig_label(args)})": traj}, plot_path,
                    suptitle=args.command)
    print(format_table([metrics]))
    if json_path:
        json_path.write_text(json.dumps(metrics, indent=2))
    if not args.no_video:
        path = _video(traj, out / f"{args.command}_{args.controller}{ext}", opts)
        print(f"video: {path}")
    print(f"plot: {plot_path}")
    return 0


#: the partition slice of each EMPC law on the page of ``all``
PAGE_SLICE = "p,lambda"  # pitch steers travel: the slice with the most regions of the laws


def _law_info(ctrl, name: str, out_dir: Path) -> dict | None:
    """An explicit law's region count, offline solve time, digest and partition slice (PNG in
    ``out_dir/partitions``), for the page; None for a controller with no partition."""
    from heli_twin import slices

    if getattr(ctrl, "solution", None) is None:
        return None
    dims, fixed = slices.parse_slice(ctrl.tracking, PAGE_SLICE, None)
    path, _ = slices.plot(ctrl, dims, fixed, out_dir / "partitions" / f"{name}.png", title=f"{name} law")
    return {"regions": int(ctrl.n_regions), "offline_s": ctrl.solution.info.get("solve_time_s"),
            "from_cache": bool(ctrl.from_cache), "digest": ctrl.problem.digest[:16],
            "slice": f"partitions/{path.name}", "dims": PAGE_SLICE.replace(",", ", ")}


def _checked_design(args, names: list[str], rig, single: bool = False) -> dict:
    """Per scenario, the MPCDesign of its laws from the design flags, checked (the law's spec is
    built, not solved) before any simulation; ``single``: ``--preview`` on a regulation scenario
    is an error (in ``all`` it applies to the tracking laws only, as the default's does)."""
    from heli_twin import baselines

    design = design_cli.design_of(args)
    out = {}
    for name in names:
        sc = SCENARIOS.get(name)
        if single and not sc.tracking and getattr(args, "preview", None) not in (None, "none"):
            raise InvalidInputError(f"a reference preview is an option of the tracking laws; {name!r} is a "
                                    f"regulation scenario (its set point never moves)")
        out[name] = design_cli.for_scenario(design, sc.tracking)
        if design != baselines.DEFAULT_DESIGN:
            baselines.mpc_spec(sc, baselines.design_params(sc, rig), out[name])
    return out


def _all_job(name: str, controller: str, plant: str, rig, label: str, every_sample: bool, out: str,
             opts: dict, ext: str, video: bool, poster: bool,
             duration: float | None = None, design=None) -> tuple[dict, str, dict | None]:
    """One run of ``all`` on a worker: simulate, save the trajectory, render its video and poster
    (``poster``: also the README's ``posters/NAME.png``); (metrics, message, law for the page)."""
    import shutil

    t1 = time.perf_counter()
    traj, ctrl = _run_with(name, controller, plant, rig, duration, every_sample, label, design)
    out_dir = Path(out)
    traj.save(out_dir / f"{name}_{controller}.npz")
    msg = f"{name:12s} {controller:4s} simulated in {time.perf_counter() - t1:.1f} s"
    if video:
        own = out_dir / "posters" / "runs" / f"{name}_{controller}.png"
        path = _video(traj, out_dir / f"{name}_{controller}{ext}", opts, own)
        if poster and own.exists():
            shutil.copyfile(own, out_dir / "posters" / f"{name}.png")
        msg += f", video {path}"
    return traj.metrics(), msg, _law_info(ctrl, name, out_dir)


def _side_by_side_job(name: str, first: str, second: str, out: str, opts: dict, ext: str) -> str:
    from heli_twin.trajectory import Trajectory

    out_dir = Path(out)
    a, b = (Trajectory.load(out_dir / f"{name}_{c}.npz") for c in (first, second))
    return str(_video(a, out_dir / f"{name}_{first}_vs_{second}{ext}", opts, other=b))


def _all(args) -> int:
    """Every scenario x controller of ``all``: the runs and their videos as tasks on a Dask
    LocalCluster (one worker per core unless --workers), the longest law build first."""
    from distributed import as_completed

    from heli_twin.campaigns.engine import connect
    from heli_twin.plots import plot_comparison
    from heli_twin.trajectory import Trajectory

    out, opts, ext = _prepare_outputs(args)
    names = _scenario_list(args.scenarios)
    duration = _duration(args.duration)
    designs = _checked_design(args, names, rig_of(args))
    t0 = time.perf_counter()
    in_all = [n for n, e in CONTROLLERS.items() if e.in_all]
    # the runs whose laws take longest to build go first, so the other workers render meanwhile;
    # a law is solved by the first run that needs it and read from the cache by the others
    jobs = sorted(((name, c) for name in names for c in in_all),
                  key=lambda j: not (CONTROLLERS.get(j[1]).mpc and SCENARIOS.get(j[0]).tracking))
    client, cluster = connect(None, args.workers)
    results, laws = {}, {}
    try:
        rig, label = rig_of(args), rig_label(args)
        futures = {client.submit(_all_job, name, c, args.plant, rig, label, args.every_sample, str(out),
                                 opts, ext, not args.no_video, c == in_all[0], duration, designs[name],
                                 pure=False): (name, c)
                   for name, c in jobs}
        pairs, sides = [], []
        if args.side_by_side and not args.no_video and len(in_all) >= 2:
            pairs = [(name, *in_all[:2]) for name in names]
        for fut in as_completed(futures):
            metrics, msg, law = fut.result()
            results[futures[fut]] = metrics
            if law is not None:
                laws[futures[fut][0]] = law
            print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", flush=True)
            for pair in [p for p in pairs if (p[0], p[1]) in results and (p[0], p[2]) in results]:
                pairs.remove(pair)  # both runs saved: their side-by-side video is a task of its own
                sides.append(client.submit(_side_by_side_job, *pair, str(out), opts, ext, pure=False))
        for side in sides:
            print(f"           side by side: {side.result()}", flush=True)
    finally:
        client.close()
        cluster.close()
    ordered = [results[(name, c)] for name in names for c in in_all]
    for name in names:
        trajs = {c.upper(): Trajectory.load(out / f"{name}_{c}.npz") for c in in_all}
        plot_comparison(trajs, out / f"{name}.png", suptitle=f"{name} ({args.plant}, {rig_label(args)})")
    (out / "metrics.json").write_text(json.dumps(ordered, indent=2))
    print(format_table(ordered))
    page = _all_page(args, out, ordered, in_all, names, laws, None if args.no_video else ext)
    print(f"plots, metrics.json and videos in {out}/ ({time.perf_counter() - t0:.0f} s)")
    print(f"page: {page.resolve()}")
    return 0


def _all_page(args, out: Path, ordered: list[dict], in_all: list[str], names: list[str], laws: dict,
              ext: str | None) -> Path:
    """run.json (provenance and laws) and index.html of a run of ``all``."""
    from heli_twin import claims, page

    info = page.provenance(rig_label(args), args.params, profile=args.profile, plant=args.plant,
                           duration_s=args.duration)
    (out / "run.json").write_text(json.dumps({**info, "laws": laws}, indent=2))
    return page.run_page(out, ordered, scenarios={n: SCENARIOS.get(n).description for n in names},
                         controllers=in_all, verdicts=claims.verdicts(ordered, args.profile), laws=laws,
                         info=info, video_ext=ext)


def _scenario_list(text: str | None) -> list[str]:
    """The scenarios of ``all --scenarios a,b`` (every one by default), checked."""
    if not text:
        return list(SCENARIOS)
    names = [w.strip() for w in text.split(",") if w.strip()]
    for n in names:
        SCENARIOS.get(n)  # an unknown name: one line that lists the valid ones
    if len(set(names)) != len(names) or not names:
        raise InvalidInputError(f"--scenarios must name each scenario once, got {text!r}")
    return [n for n in SCENARIOS if n in names]


def _duration(value: float | None) -> float | None:
    """A ``--duration`` in simulated seconds, checked (None: the scenario's own)."""
    if value is not None and (not math.isfinite(value) or value <= 0):
        raise InvalidInputError(f"--duration must be a positive number of seconds, got {value}")
    return value


def format_table(results: list[dict]) -> str:
    """The metrics of several runs as one fixed-width table (degrees, seconds, volts)."""
    head = (f"{'scenario':12s} {'ctrl':5s} {'plant':6s} | {'eps os':>6s} {'eps ts':>6s} {'eps off':>7s} | "
            f"{'lam os':>6s} {'lam ts':>6s} {'lam off':>7s} | {'p off':>6s} | {'|u|pk':>5s} {'clip':>5s} "
            f"{'viol':>5s} {'ctl us':>7s}")
    lines = [head, "-" * len(head)]

    def ts(v):
        return "  none" if v is None else f"{v:6.1f}"

    for m in results:
        e, p, lam = (m["axes"][k] for k in ("elevation", "pitch", "travel"))
        lines.append(
            f"{m['scenario']:12s} {m['controller']:5s} {m['plant']:6s} | {e['overshoot_deg']:6.2f} "
            f"{ts(e['settling_time_s'])} {e['max_offset_deg']:7.2f} | {lam['overshoot_deg']:6.2f} "
            f"{ts(lam['settling_time_s'])} {lam['max_offset_deg']:7.2f} | {p['max_offset_deg']:6.2f} | "
            f"{m['u_peak_abs_V']:5.1f} {m['clip_count']:5d} {m['constraint_violations']:5d} "
            f"{m['controller_time_us']['median']:7.1f}")
    lines.append("os: overshoot [deg], ts: 2 % settling time [s] (none: never settles), off: max offset "
                 "[deg], ctl us: controller time per call (median)")
    return "\n".join(lines)


def _export(args) -> int:
    from heli_twin import deploy

    out = _writable(args.out, "C code")
    rig = rig_of(args, "lab")
    design = _checked_design(args, [args.law], rig, single=True)[args.law]
    ex = deploy.export(args.law, out, prefix=args.prefix, real="float" if args.float else "double",
                       reduce=args.reduce, rig=rig, mpc_design=design)
    st = ex.code.stats
    for path in (ex.header, ex.source):
        print(f"{path}  {path.stat().st_size:>10,d} bytes")
    print(f"{st['regions']} regions, {st['laws']} distinct laws, tree {st['nodes']} nodes (depth "
          f"{st['depth']}), {st['data_bytes']:,d} bytes of {st['real']} data; compile with: "
          f"cc -std=c99 -O2 -c {ex.source}")
    wc = st["worst_case"]
    print(f"worst case of one evaluation (static bound, also in the header): {wc['rows']} half-space rows "
          f"(tree depth {wc['depth']}), {wc['flops']:,d} flops, about {wc['bytes']:,d} bytes of tables read")
    return 0


def _partition(args) -> int:
    from heli_twin import baselines, slices

    scenario = SCENARIOS.get(args.law)
    dims, fixed = slices.parse_slice(scenario.tracking, args.dims, args.at)
    names = [n for n, _ in slices.parameters(scenario.tracking)]
    out = _writable(args.out or RENDERS / f"partition_{args.law}_{names[dims[0]]}_{names[dims[1]]}.png",
                    "plot")
    ctrl = baselines.make("empc", scenario, params=rig_of(args))
    path, _ = slices.plot(ctrl, dims, fixed, out, title=f"{args.law} law")
    print(f"partition slice: {path}")
    return 0


def _fidelity(args) -> int:
    from heli_twin.fidelity import format_table as fid_table
    from heli_twin.fidelity import run_all

    rows = run_all(rig_of(args))
    print(f"physics fidelity, rig {rig_label(args)!r}")
    print(fid_table(rows))
    failed = [r for r in rows if not r.passed]
    print(f"{len(rows) - len(failed)} of {len(rows)} checks pass")
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    """``python -m heli_twin.run``: the exit code (2 on bad input, with one line on stderr)."""
    parser = build_parser()
    valid = ", ".join(("fidelity", *SCENARIOS, "all", "list", "export", "partition", "campaign", "excite",
                       "identify"))
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        print(f"error: {exc} (valid subcommands: {valid}; see --help)", file=sys.stderr)
        return 2
    if args.command is None:
        print(f"error: a subcommand is required: {valid}", file=sys.stderr)
        return 2
    logging.basicConfig(level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.command == "fidelity":
            return _fidelity(args)
        if args.command == "all":
            return _all(args)
        if args.command == "list":
            print(registry_tables(args.markdown), end="")
            return 0
        if args.command == "export":
            return _export(args)
        if args.command == "partition":
            return _partition(args)
        if args.command == "campaign":
            from heli_twin.campaigns import cli as campaign_cli

            return campaign_cli.main(args)
        if args.command in ("excite", "identify"):
            from heli_twin.identify import cli as identify_cli

            return getattr(identify_cli, args.command)(args)
        return _experiment(args)
    except ControlError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
