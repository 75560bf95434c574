"""The house rules: registries drive the CLI, the README and the sweeps; no import side
effects; plants behind one protocol; the rig and the scenario travel with a trajectory."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from controllers.errors import InvalidInputError, UnknownNameError
from heli_twin import baselines, loop, scenarios
from heli_twin.baselines import CONTROLLERS
from heli_twin.gl import BACKENDS
from heli_twin.params import HeliParams
from heli_twin.plants import PLANTS, LinearPlant, Plant, amplifier
from heli_twin.registry import Registry
from heli_twin.run import build_parser, registry_tables
from heli_twin.scenarios import SCENARIOS
from heli_twin.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[2]


def _python(code: str, **env) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "MPLBACKEND")}
    clean.update(env)
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=clean, capture_output=True,
                          text=True, timeout=300)


# --- registries -----------------------------------------------------------------------------------

def test_registry_refuses_duplicates_and_lists_valid_names():
    reg: Registry[int] = Registry("widget")
    reg.add("a", 1)
    with pytest.raises(InvalidInputError, match="already registered"):
        reg.add("a", 2)
    with pytest.raises(UnknownNameError, match="valid widgets are: a"):
        reg.get("b")
    assert reg.names() == ("a",) and "a" in reg and len(reg) == 1


def test_cli_choices_come_from_the_registries():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(SCENARIOS.names()) | {"fidelity", "all", "list", "export", "partition", "campaign",
                                     "excite", "identify"} \
        == set(sub.choices)
    from heli_twin.campaigns import CAMPAIGNS

    camp = {a.dest: a for a in sub.choices["campaign"]._actions}
    assert tuple(camp["campaign"].choices) == CAMPAIGNS.names()
    exp = {a.dest: a for a in sub.choices["regulation"]._actions}
    assert tuple(exp["controller"].choices) == CONTROLLERS.names()
    assert tuple(exp["plant"].choices) == PLANTS.names()
    assert tuple(exp["gl"].choices) == BACKENDS.names()


def test_readme_tables_are_the_registries():
    readme = (ROOT / "README.md").read_text()
    begin, end = "<!-- registry-tables:begin -->\n", "<!-- registry-tables:end -->"
    block = readme[readme.index(begin) + len(begin):readme.index(end)]
    assert block.strip() == registry_tables(markdown=True).strip(), \
        "README's tables are stale: paste `python -m heli_twin.run list --markdown`"


def test_controller_periods_come_from_the_entry():
    paper = HeliParams.profile("paper")
    sc = scenarios.get("regulation")
    for name, entry in CONTROLLERS.items():
        ctrl = baselines.make(name, sc)
        assert ctrl.period_s == entry.period_s(paper, tracking=sc.tracking)
        assert baselines.make(name, sc, every_sample=True).period_s == 1.0 / paper.sample_rate_hz
    assert CONTROLLERS.get("empc").period_s(paper) == 0.5  # the paper's Ts, from heli_twin.weights
    # the laws that hold a set point run at MPCDesign.hold_ts_s; the paper's design keeps 0.5 s
    assert CONTROLLERS.get("empc").period_s(paper, tracking=False) == 0.25
    assert baselines.make("empc", sc, design=baselines.MPCDesign.paper()).period_s == 0.5


# --- plants ---------------------------------------------------------------------------------------

def test_plants_implement_the_protocol_and_loop_takes_an_object():
    from heli_twin.twin import HeliPlant

    params = HeliParams.profile("paper")
    for name in PLANTS:
        assert isinstance(PLANTS.get(name).build(params), Plant), name
    assert isinstance(HeliPlant(params), Plant) and isinstance(LinearPlant(params), Plant)
    assert not isinstance(object(), Plant)
    sc = scenarios.get("regulation")
    heavy = params.replace(m_w=1.9)
    traj = loop.run(sc, baselines.make("pid", sc), plant=LinearPlant(heavy), duration_s=1.0)
    assert traj.params == heavy and traj.meta["plant"] == "LinearPlant"
    with pytest.raises(InvalidInputError, match="Plant interface"):
        loop.run(sc, baselines.make("pid", sc), plant=object(), duration_s=1.0)
    with pytest.raises(InvalidInputError, match="ads_installed"):
        ads = scenarios.get("ads")
        loop.run(ads, baselines.make("pid", ads), plant=LinearPlant(params), duration_s=1.0)


def test_amplifier_clips_in_one_place():
    assert amplifier(3.9, (1.0, -1.0), 24.0) == (4.9, 2.9, False)
    assert amplifier(3.9, (30.0, -40.0), 24.0) == (24.0, -24.0, True)
    lin = LinearPlant(HeliParams.profile("paper"))
    lin.reset(np.zeros(6))
    lin.step((100.0, 0.0), 0.002)
    np.testing.assert_allclose(lin.voltages(), [24.0, lin.v_op])


def test_heliplant_pose_api():
    from heli_twin.twin import HeliPlant

    plant = HeliPlant(HeliParams.profile("paper", ads_installed=True))
    plant.set_pose(np.radians([10.0, -5.0, 30.0]), ads_m=0.05)
    np.testing.assert_allclose(plant.state()[:3], np.radians([10.0, -5.0, 30.0]))
    assert plant.ads_position() == pytest.approx(0.05)
    with pytest.raises(InvalidInputError, match="finite"):
        plant.set_pose([np.nan, 0, 0])


# --- the rig and the scenario travel with the trajectory ---------------------------------------------

def test_trajectory_round_trips_params_and_scenario_exactly(tmp_path):
    custom = HeliParams.profile("lab", m_w=1.0 / 3.0 + 1.5, k_f=0.1188 * (1 + 1e-15))
    sc = scenarios.get("interference")
    traj = loop.run(sc, baselines.make("pid", sc), plant="linear", profile=custom, duration_s=21.0)
    back = Trajectory.load(traj.save(tmp_path / "t.npz"))
    assert back.params == custom and back.params.m_w == custom.m_w  # bit for bit
    assert back.scenario == sc and back.disturbance_start_s == 20.0
    assert back.metrics() == traj.metrics()
    short = loop.run(sc, baselines.make("pid", sc), plant="linear", duration_s=5.0)
    assert short.disturbance_start_s is None  # the push never happened in a 5 s run


def test_disturbances_are_scheduled_from_the_scenario():
    sc = scenarios.get("ads")
    traj = loop.run(sc, baselines.make("pid", sc), plant="linear", duration_s=22.0)
    assert [e["event"] for e in traj.meta["events"]] == ["ads_start"]
    assert traj.meta["events"][0]["t"] == pytest.approx(20.0)
    assert traj.ads[traj.t < 20.0].max() == 0.0 and np.abs(traj.ads).max() > 0.005
    assert traj.params.ads_installed


# --- no side effects at import ----------------------------------------------------------------------

def test_imports_have_no_side_effects():
    res = _python("""
        import os, sys, matplotlib
        matplotlib.use("svg")
        import heli_twin, heli_twin.plots, heli_twin.metrics, heli_twin.scenarios, heli_twin.run
        heli_twin.run.build_parser()  # the command line's start-up (its choices, before any work)
        assert "MUJOCO_GL" not in os.environ and "PYOPENGL_PLATFORM" not in os.environ, "env set"
        assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
        heavy = [m for m in ("mujoco", "proxsuite", "highspy", "numba", "controllers.mpqp.solver")
                 if m in sys.modules]
        assert not heavy, heavy
        import controllers.mpqp.lp as lp
        assert not lp._BANNER_SILENCED, "HiGHS touched at import"
        print("ok")
    """)
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr[-2000:]


def test_user_mujoco_gl_wins_and_render_works_after_mujoco_was_imported():
    code = """
        import numpy as np
        import heli_twin.twin  # imports mujoco before any backend was chosen
        from heli_twin import render
        with render.RigRenderer(render.HeliParams.profile("paper"), 64, 48) as rr:
            img = rr.frame(np.zeros(6))
        print(render.check_backend(None), float(img.std()) > 5)
    """
    res = _python(code)
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split() == ["osmesa", "True"]
    res = _python(code.replace("import heli_twin.twin  #", "#"), MUJOCO_GL="egl")
    assert res.returncode == 0, res.stderr[-2000:]
    assert res.stdout.split() == ["egl", "True"]


def test_the_layout_blocks_are_current_and_list_every_module():
    from heli_twin import docblocks, layout

    assert docblocks.read(ROOT / "README.md", "layout") == layout.summary(), \
        "README's layout is stale: run `python -m heli_twin.layout --write`"
    table = docblocks.read(ROOT / "docs" / "architecture.md", "modules")
    assert table == layout.table(), "docs/architecture.md is stale: python -m heli_twin.layout --write"
    on_disk = sorted(p.relative_to(ROOT).as_posix() for pkg in ("controllers", "heli_twin")
                     for p in (ROOT / pkg).rglob("*.py")
                     if "__pycache__" not in p.parts and "_models" not in p.parts)
    assert len(on_disk) > 60
    missing = [rel for rel in on_disk if f"`{rel}`" not in table]
    assert not missing, missing


def test_a_generated_block_without_markers_is_a_clear_error(tmp_path):
    from heli_twin import docblocks

    doc = tmp_path / "doc.md"
    doc.write_text("text\n<!-- x:begin -->\nold\n<!-- x:end -->\nmore\n")
    docblocks.write(doc, "x", "new")
    assert docblocks.read(doc, "x") == "new" and doc.read_text().endswith("more\n")
    with pytest.raises(InvalidInputError, match="no <!-- y:begin -->"):
        docblocks.write(doc, "y", "z")


def test_the_readme_is_a_guide():
    """At most 250 lines, no dated figures, every document it links exists."""
    import re

    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 250
    assert not re.search(r"20\d\d-\d\d-\d\d|this session|before this", readme)
    for link in re.findall(r"\]\(((?:docs/)?[\w./-]+\.md|LICENSE)\)", readme):
        assert (ROOT / link).is_file(), link


def test_one_owner_of_time_and_of_clipping():
    """The sample period is computed in HeliParams alone (sample_period_s, samples_per_period:
    one rounding rule) and the voltages are clipped in plants.amplifier alone."""
    import re

    timing = re.compile(r"[/*]\s*[\w.]*sample_rate_hz|sample_rate_hz\s*[/*]")
    clipping = re.compile(r"(min\(max\(|np\.clip\().*v_max")
    for path in sorted((ROOT / "heli_twin").rglob("*.py")) + sorted((ROOT / "controllers").rglob("*.py")):
        text = path.read_text()
        if path.name != "params.py":
            assert not timing.search(text), f"{path.relative_to(ROOT)} computes the sample period itself"
        if path.name != "plants.py":
            assert not clipping.search(text), f"{path.relative_to(ROOT)} clips the voltages itself"
    p = HeliParams.profile("paper")
    assert p.samples_per_period(0.5) == 250 and p.samples_per_period(p.sample_period_s) == 1
    for bad in (0.0011, 0.0, -0.5, float("nan"), "x"):
        with pytest.raises(InvalidInputError, match="whole multiple of the sample period"):
            p.samples_per_period(bad)


def test_one_error_base_under_two_names():
    """The solver's package names the base neutrally; the twin's package gives it the project's
    name; every error of both derives from it."""
    import heli_twin
    from controllers import errors

    assert heli_twin.HeliTwinError is errors.ControlError
    subclasses = [c for c in vars(errors).values()
                  if isinstance(c, type) and issubclass(c, Exception) and not issubclass(c, Warning)]
    assert len(subclasses) > 8 and all(issubclass(c, heli_twin.HeliTwinError) for c in subclasses)
