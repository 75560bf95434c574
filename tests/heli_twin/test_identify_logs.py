"""Logs of the rig: the formats identify reads, and the clear errors for logs it cannot use."""

import math

import numpy as np
import pytest
from scipy.io import savemat

from controllers.errors import DataError
from heli_twin.identify.logs import RigLog, check, read_log, write_csv

RATE = 500.0


def _log(seconds=25.0, rate=RATE):
    t = np.arange(int(seconds * rate)) / rate
    volts = np.column_stack([4 + np.sin(t), 4 - np.sin(t)])
    angles = np.column_stack([0.1 * np.sin(0.5 * t), 0.05 * np.cos(t), 0.3 * np.sin(0.1 * t)])
    return RigLog(t, volts, angles, "test")


def test_csv_round_trips_in_radians_and_degrees(tmp_path):
    log = _log()
    for degrees in (False, True):
        path = write_csv(log, tmp_path / f"log_{degrees}.csv", degrees=degrees)
        back = read_log(path)
        np.testing.assert_allclose(back.angles, log.angles, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(back.volts, log.volts, rtol=1e-9)
        assert back.meta["angle_units"]["eps"] == ("deg" if degrees else "rad")
        check(back, 1 / RATE)


def test_csv_accepts_the_long_names_and_extra_columns(tmp_path):
    log = _log()
    path = tmp_path / "long.csv"
    data = np.column_stack([log.t, np.degrees(log.angles), log.volts, np.zeros(len(log.t))])
    np.savetxt(path, data, delimiter=",", comments="",
               header="time [s],elevation [deg],pitch [deg],travel [deg],V_f [V],V_b [V],ads [m]")
    back = read_log(path)
    np.testing.assert_allclose(back.angles, log.angles, atol=1e-9)


def test_npz_and_quarc_mat_files(tmp_path):
    log = _log()
    np.savez(tmp_path / "log.npz", t=log.t, V_f=log.volts[:, 0], V_b=log.volts[:, 1],
             eps_deg=np.degrees(log.angles[:, 0]), p=log.angles[:, 1], **{"lambda": log.angles[:, 2]})
    np.testing.assert_allclose(read_log(tmp_path / "log.npz").angles, log.angles, atol=1e-12)
    # QUARC's To File: one matrix, time in the first row, the signals below in the block's order
    mat = np.vstack([log.t, np.degrees(log.angles[:, 1]), np.degrees(log.angles[:, 0]),
                     np.degrees(log.angles[:, 2]), log.volts.T])
    savemat(tmp_path / "rig.mat", {"heli": mat})
    back = read_log(tmp_path / "rig.mat", columns=("p", "eps", "lambda", "V_f", "V_b"), angle_unit="deg")
    np.testing.assert_allclose(back.angles, log.angles, atol=1e-12)
    with pytest.raises(DataError, match="has 6 rows; --columns names 4 signals"):
        read_log(tmp_path / "rig.mat", columns=("p", "eps", "lambda", "V_f"))


def test_missing_channel_is_named(tmp_path):
    path = tmp_path / "no_pitch.csv"
    log = _log()
    np.savetxt(path, np.column_stack([log.t, log.volts, log.angles[:, [0, 2]]]), delimiter=",", comments="",
               header="t [s],V_f [V],V_b [V],eps [rad],lambda [rad]")
    with pytest.raises(DataError, match="no p channel"):
        read_log(path)


def test_nan_rows_are_counted_with_their_times_never_dropped(tmp_path):
    log = _log()
    log.angles[[100, 101, 5000], 1] = np.nan
    log.volts[7000, 0] = np.inf
    path = write_csv(log, tmp_path / "nan.csv")
    times = r"\(at t = 0\.200, 0\.202, 10\.000, 14\.000 s\)"
    with pytest.raises(DataError, match=r"4 rows hold NaN or inf " + times):
        read_log(path)


def test_degrees_declared_as_radians_are_caught(tmp_path):
    log = _log()
    log.angles = np.degrees(log.angles)  # written as numbers in degrees under a [rad] header
    path = write_csv(log, tmp_path / "deg.csv")
    with pytest.raises(DataError, match="looks like degrees"):
        read_log(path)


def test_time_rate_and_length_are_checked():
    log = _log()
    bad = log.window(0, len(log.t))
    bad.t = bad.t.copy()
    bad.t[300] = bad.t[299]
    with pytest.raises(DataError, match="time does not increase"):
        check(bad, 1 / RATE)
    with pytest.raises(DataError, match="the rig samples at 500 Hz"):
        check(_log(rate=1000.0), 1 / RATE)
    with pytest.raises(DataError, match="at least 20 s"):
        check(_log(seconds=10.0), 1 / RATE)
    gap = _log()
    gap.t = np.concatenate([gap.t[:1000], gap.t[1100:]])
    gap.volts, gap.angles = gap.volts[:len(gap.t)], gap.angles[:len(gap.t)]
    with pytest.raises(DataError, match="1 gaps or jumps"):
        check(gap, 1 / RATE)


def test_unknown_units_and_suffixes(tmp_path):
    path = tmp_path / "units.csv"
    path.write_text("t [s],V_f [V],V_b [V],eps [grad],p [rad],lambda [rad]\n0,1,1,0,0,0\n")
    with pytest.raises(DataError, match="eps is in 'grad'"):
        read_log(path)
    (tmp_path / "x.txt").write_text("")
    with pytest.raises(DataError, match=".csv, .npz or .mat"):
        read_log(tmp_path / "x.txt")
    with pytest.raises(DataError, match="no log at"):
        read_log(tmp_path / "missing.csv")
    assert math.isclose(_log().duration_s, 25.0 - 1 / RATE)
