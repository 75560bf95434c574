"""The compiled controller call (controllers.step_kernel) gives the numpy path's inputs: with
and without an observer, with u(k-1) and a reference in theta, outside the partition and the
box, and in the closed loop; and it fails the way the numpy path fails."""

import warnings

import numpy as np
import pytest

from controllers.errors import InvalidInputError, ShapeError


def _inputs(law, xs, compiled: bool):
    """The law's inputs over the sequence ``xs`` from a reset (u(k-1) carries over), and its
    outside count."""
    law.compiled_call = compiled
    law.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        out = np.array([law(x, 0.5 * k) for k, x in enumerate(xs)])
    count = law.outside_count
    law.compiled_call = True
    law.reset()
    return out, count


@pytest.mark.parametrize("name", ["reg_empc", "track_empc"])
def test_compiled_call_equals_numpy_path(name, request):
    law = request.getfixturevalue(name)
    assert law._fast is not None  # the tree's law takes the compiled call
    lo, hi = law.theta_box[0][:6], law.theta_box[1][:6]
    rng = np.random.default_rng(5)
    span = hi - lo
    xs = rng.uniform(lo - 0.2 * span, hi + 0.2 * span, (400, 6))  # some beyond the box, some outside
    fast, n_fast = _inputs(law, xs, True)
    slow, n_slow = _inputs(law, xs, False)
    assert n_fast == n_slow > 0  # the same calls fell outside the partition
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)


def test_a_strided_reference_reads_as_the_numpy_path(track_empc):
    """A reference may return a strided view; the compiled version's entry point reads its arrays
    as C-contiguous, so the law hands it a contiguous copy: the same inputs as the numpy path."""
    law = track_empc
    own = law.reference
    store = np.radians([5.0, 99.0, 0.0, 99.0, -20.0, 99.0])
    law.reference = lambda t: store[::2]  # every other entry: a strided view
    assert not law.reference(0.0).flags.c_contiguous
    xs = np.random.default_rng(9).uniform(-0.05, 0.05, (30, 6))
    try:
        fast, _ = _inputs(law, xs, True)
        slow, _ = _inputs(law, xs, False)
    finally:
        law.reference = own
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)
    assert np.abs(fast).max() > 1e-3  # V: the set point moves the inputs


def test_compiled_call_errors(reg_empc, track_empc):
    with pytest.raises(InvalidInputError, match="finite"):
        reg_empc(np.array([0.0, np.nan, 0, 0, 0, 0]))
    with pytest.raises(ShapeError, match="6 entries"):
        reg_empc(np.zeros(5))
    with pytest.raises(InvalidInputError, match="finite"):
        track_empc(np.full(6, np.inf))


@pytest.fixture(scope="module")
def offset_free(tmp_path_factory):
    from heli_twin import baselines
    from heli_twin.params import rig_of
    from heli_twin.scenarios import SCENARIOS

    sc = SCENARIOS.get("regulation")
    law = baselines.make("empc", sc, params=rig_of("paper"), every_sample=False)
    assert law.observer is not None and law._fast is not None
    return sc, law


def test_compiled_call_with_observer_in_the_loop(offset_free):
    """The closed loop (observer fed every held sample, the law every 0.5 s) runs the same
    trajectory either way, to round-off."""
    from heli_twin import loop

    sc, law = offset_free
    runs = {}
    for compiled in (True, False):
        law.compiled_call = compiled
        runs[compiled] = loop.run(sc, law, plant="twin", profile="paper", duration_s=10.0)
    law.compiled_call = True
    assert np.abs(runs[True].x - runs[False].x).max() < 1e-9  # rad, rad/s
    assert np.abs(runs[True].volts - runs[False].volts).max() < 1e-9  # V


def test_entry_point_and_the_one_sample_fold(offset_free):
    """The call runs the compiled version's own entry point (not numba's dispatcher) and gives the
    numpy path's input to round-off, whether it folds one sample (the loop's call: the compact
    [Phi | Gamma | L] block) or several (the powers)."""
    from controllers.step_kernel import step

    _, law = offset_free
    entry = law._fast.call
    assert entry is not step and callable(entry)
    ys = np.random.default_rng(3).normal(scale=0.05, size=(8, 3))  # rad
    outs = {}
    for name in ("entry", "dispatch", "numpy"):
        law._fast.call = step if name == "dispatch" else entry
        law.compiled_call = name != "numpy"
        law.reset()
        u = []
        for k, y in enumerate(ys):
            for _ in range(k % 3):  # 0, 1 or 2 samples buffered before the call's own
                law.observer.observe(y * 0.9)
            u.append(law(y, 0.5 * k))
        outs[name] = np.array(u)
    law._fast.call, law.compiled_call = entry, True
    law.reset()
    assert np.abs(outs["entry"] - outs["dispatch"]).max() == 0.0  # the same compiled code
    assert np.abs(outs["entry"] - outs["numpy"]).max() < 1e-9  # V
    assert np.abs(outs["entry"]).max() > 1e-3  # the inputs move: the comparison means something


def test_bad_measurement_keeps_the_observer_samples(offset_free):
    _, law = offset_free
    ob = law.observer
    law.reset()
    for y in np.zeros((3, 3)):
        ob.observe(y)
    pending = ob.pending
    assert pending > 0
    with pytest.raises(InvalidInputError, match="finite"):
        law(np.array([np.nan, 0.0, 0.0]))
    assert ob.pending == pending  # nothing was folded
    x_before, _ = ob.estimate()  # folds them (the numpy path's estimate)
    law.reset()
    for y in np.zeros((3, 3)):
        ob.observe(y)
    law(np.zeros(3))
    assert ob.pending == 0
    x_after, _ = ob.estimate()
    assert np.all(np.isfinite(x_after)) and x_before.shape == x_after.shape
    law.reset()


def test_a_copied_law_keeps_its_state_its_own(offset_free):
    """pickle and deepcopy part the views of the working array; the copy builds its own."""
    import copy
    import pickle

    _, law = offset_free
    law.reset()
    rng = np.random.default_rng(2)
    ys = rng.normal(0.0, 0.02, (40, 3))
    for y in ys[:20]:
        law.observer.observe(y)
        law(y)
    for twin in (pickle.loads(pickle.dumps(law)), copy.deepcopy(law)):
        a, b = [], []
        for y in ys[20:]:
            for ctrl, out in ((law, a), (twin, b)):
                ctrl.observer.observe(y)
                out.append(ctrl(y))
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        assert twin.observer._a is not law.observer._a
        np.testing.assert_allclose(twin.observer.estimate()[0], law.observer.estimate()[0], atol=1e-12)
        law.reset()
        for y in ys[:20]:
            law.observer.observe(y)
            law(y)
    law.reset()


@pytest.mark.parametrize("preview", ["window", "ramp"])
def test_compiled_call_of_a_preview_law_in_the_loop(preview):
    """The default tracking law sees its coming set points (theta's ``preview`` block), a ramp
    law the least-squares line through them (``ramp``): the compiled call reads them as its
    reference array and runs the lab tracking run of the numpy path, through the first
    elevation step (12.5 s), to round-off."""
    from heli_twin import baselines, loop
    from heli_twin.params import HeliParams
    from heli_twin.scenarios import SCENARIOS

    sc = SCENARIOS.get("tracking")
    law = baselines.make("empc", sc, params=HeliParams.profile("lab"),
                         design=baselines.MPCDesign(preview=preview))
    blocks = dict(law.layout)
    assert ("preview" in blocks) == (preview == "window") and ("ramp" in blocks) == (preview == "ramp")
    assert law._fast is not None  # the compiled call, not the numpy path
    runs = {}
    for compiled in (True, False):
        law.compiled_call = compiled
        runs[compiled] = loop.run(sc, law, plant="twin", profile="lab", duration_s=15.0)
    law.compiled_call = True
    assert np.abs(np.degrees(runs[True].ref[:, 0])).max() > 7.0  # the run met a step
    assert np.abs(runs[True].x - runs[False].x).max() < 1e-9  # rad, rad/s
    assert np.abs(runs[True].volts - runs[False].volts).max() < 1e-9  # V
