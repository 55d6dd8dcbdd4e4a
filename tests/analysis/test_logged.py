"""Logged-data analysis (analysis/_logged.py, report section 8): round trip through the simulator,
bad files, the smoothing differentiator."""

import numpy as np
import pytest

import ehsa_jax as ej
import ehsa_jax.analysis as M
from ehsa_jax._constants import GRAVITY
from helpers import optimised

CAR = ej.sunswift_vii("table")


@pytest.fixture(scope="module")
def run():
    r = ej.simulate(CAR, 55.44 / 3.6, 32e-6, seeds=1, duration=20.0, dtype="float64", record=True)
    return r


def _write(tmp_path, run, rate_hz=1000.0, noise=True, name="log.csv"):
    rec = run.record
    rng = np.random.default_rng(0)
    t = rec["t_s"]
    stroke = rec["stroke"][0]  # (steps, corners) at the damper, m
    acc = rec["body_acc"][0][:, 0]  # heave acceleration at the CoG, m/s^2
    if rate_hz != 1000.0:  # a slow logger samples the signals at its own instants
        ts = np.arange(t[0], t[-1], 1.0 / rate_hz)
        stroke = np.stack([np.interp(ts, t, stroke[:, i]) for i in range(stroke.shape[1])], axis=1)
        acc, t = np.interp(ts, t, acc), ts
    n = t.size
    cols = {
        "stroke_FL": 1e3 * stroke[:, 0] + (0.02 * rng.standard_normal(n) if noise else 0),  # mm, 0.02 mm noise
        "stroke_FR": 1e3 * stroke[:, 1] + (0.02 * rng.standard_normal(n) if noise else 0),
        "chassis_acc": (acc + G_OFFSET + (0.02 * rng.standard_normal(n) if noise else 0)) / GRAVITY,  # in g, gravity in
        "speed": np.full(n, 55.44) + (0.1 * rng.standard_normal(n) if noise else 0),
    }
    return M.write_log(tmp_path / name, t, cols, units={"stroke_FL": "mm", "stroke_FR": "mm", "chassis_acc": "g", "speed": "km/h"})


G_OFFSET = GRAVITY


def test_round_trip_1khz_recovers_power_and_awz(tmp_path, run):
    a = M.analyse(M.read_log(_write(tmp_path, run)), CAR)
    s = a.summary
    for i, c in enumerate(("FL", "FR")):
        sim_p = run.metrics["power_mean_W"][0, i]
        assert abs(s["corners"][c]["power_mean_W"] / sim_p - 1) < 0.03, (c, s["corners"][c]["power_mean_W"], sim_p)
        sim_v = run.metrics["damper_velocity_rms_m_s"][0, i]
        assert abs(s["corners"][c]["damper_velocity_rms_m_s"] / sim_v - 1) < 0.03
    assert abs(s["awz_m_s2"]["iso2631"] / run.metrics["awz_m_s2"][0, 0] - 1) < 0.03
    # every Wk filter, gravity in the log or not
    for kind in ("eq17", "eq16"):
        sim = ej.simulate(CAR, 55.44 / 3.6, 32e-6, seeds=1, duration=20.0, dtype="float64", wk=kind)
        assert abs(s["awz_m_s2"][kind] / sim.metrics["awz_m_s2"][0, 0] - 1) < 0.03, kind
    assert abs(s["speed_mean_kmh"] - 55.44) < 0.01
    assert sum(s["corners"]["FL"]["velocity_histogram"]["counts"]) == a.t.size


def test_slow_logger_loses_the_wheel_hop(tmp_path, run):
    """The report's first logger sampled at 30-40 Hz: 2-3 points per wheel-hop period.
    Velocity from such data misses the high-frequency content: mean power is far too low."""
    slow = M.analyse(M.read_log(_write(tmp_path, run, rate_hz=35.0, noise=False)), CAR, window_s=0.1)
    fast = M.analyse(M.read_log(_write(tmp_path, run, noise=False, name="fast.csv")), CAR)
    ratio = slow.summary["corners"]["FL"]["power_mean_W"] / fast.summary["corners"]["FL"]["power_mean_W"]
    assert ratio < 0.7, ratio  # measured 0.49: half the harvestable power is invisible at 35 Hz


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "empty file"),
        ("t,stroke_FL\n" + "".join(f"{i},{i}\n" for i in range(3)), "only 3 data rows"),
        ("stroke_FL,speed\n" + "1,2\n" * 10, "missing time column"),
        ("t,foo\n" + "".join(f"{i},1\n" for i in range(10)), "no data columns"),
        ("t,stroke_FL\n" + "".join(f"{i},1\n" for i in range(5)) + "5,abc\n" + "6,1\n" * 4, "line 7, column 2.*not a number"),
        ("t,stroke_FL\n" + "".join(f"{i},1\n" for i in range(5)) + "3,1\n" + "".join(f"{i},1\n" for i in range(6, 10)), "line 7: time is not strictly increasing"),
        ("t,stroke_FL [inch]\n" + "".join(f"{i},1\n" for i in range(10)), "unit 'inch'"),
        ("t;stroke_FL\n" + "".join(f"{i};1;2\n" for i in range(10)), "line 2: 3 cells"),
    ],
)
def test_malformed_logs_give_clear_errors(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(ValueError, match=match):
        M.read_log(p)


def test_cli_analyse_example_log(tmp_path, capsys):
    from importlib import resources

    from ehsa_jax.cli import main

    log = resources.files("ehsa_jax").joinpath("data/example_log.csv")
    out = tmp_path / "a.json"
    with optimised():  # its calibration's Monte-Carlo runs at XLA's default level (conftest.py)
        assert main(["analyse", str(log), "--json", str(out), "--plot", str(tmp_path / "a.png"), "--segment", "0.5:5.5",
                     "--calibrate", "--seeds", "4"]) == 0
    import json

    doc = json.loads(out.read_text())
    cal = doc["calibration"]  # section 8.3 on the log's front damper velocity (made with Gd 7e-6 m^3)
    target = np.mean([doc["corners"][c]["damper_velocity_rms_m_s"] for c in ("FL", "FR")])
    assert abs(cal["simulated"] / target - 1) < 1e-3 and cal["target"] == target
    assert cal["iso_class"] == "A" and 3e-6 < cal["gd_m3"] < 15e-6, cal
    assert set(doc["corners"]) == {"FL", "FR"} and abs(doc["speed_mean_kmh"] - 55.44) < 0.05
    assert 0.02 < doc["corners"]["FL"]["damper_velocity_rms_m_s"] < 0.04  # made at 55.44 km/h, Gd 7e-6 m^3
    assert (tmp_path / "a.png").stat().st_size > 10_000
    assert main(["analyse", str(tmp_path / "missing.csv")]) == 2
    assert main(["analyse", str(log), "--segment", "9:1"]) == 2
    err = capsys.readouterr().err
    assert "missing.csv" in err and "segment" in err and "Traceback" not in err


def test_semicolon_and_header_units(tmp_path):
    p = tmp_path / "semi.csv"
    t = np.arange(200) * 2e-3
    p.write_text("time (ms);Stroke_FL (mm);speed [km/h]\n" + "".join(f"{1e3 * x};{np.sin(40 * x)};36\n" for x in t))
    log = M.read_log(p)
    assert np.allclose(log.t, t) and np.allclose(log.data["stroke_FL"], 1e-3 * np.sin(40 * t))
    assert np.allclose(log.data["speed"], 10.0)


def test_savgol_derivative_is_exact_for_cubics_and_passes_wheel_hop():
    dt = 1e-3
    t = np.arange(2000) * dt
    x = 2 * t**3 - t + 0.5
    np.testing.assert_allclose(M.savgol_derivative(x, dt)[20:-20], 6 * t[20:-20] ** 2 - 1, rtol=1e-8, atol=1e-8)
    w = 2 * np.pi * 30
    v = M.savgol_derivative(np.sin(w * t), dt)
    assert abs(np.std(v[100:-100]) / (w / np.sqrt(2)) - 1) < 0.01


@pytest.mark.parametrize("dt, window_s, order", [(1e-3, 0.012, 3), (1 / 35, 0.1, 3), (2e-3, 0.02, 2), (1e-3, 0.05, 5)])
def test_savgol_derivative_is_the_slope_of_the_local_least_squares_fit(dt, window_s, order):
    """At every point a full window away from the ends: the derivative at the centre of the
    least-squares polynomial over the window (the definition); within half a window of an end,
    the nearest full window's value."""
    x = np.cumsum(np.random.default_rng(1).standard_normal(400))
    y = M.savgol_derivative(x, dt, window_s, order)
    half = max(order // 2 + 1, int(round(window_s / dt / 2)))
    k = np.arange(-half, half + 1)  # samples
    for i in range(half, x.size - half, 7):
        slope = np.polynomial.polynomial.polyfit(k, x[i - half : i + half + 1], order)[1] / dt
        assert abs(y[i] - slope) <= 1e-8 * np.max(np.abs(y)), i  # rounding of the fit
    assert np.all(y[:half] == y[half]) and np.all(y[-half:] == y[-half - 1])
    with pytest.raises(ValueError, match="too short"):
        M.savgol_derivative(x[: 2 * half], dt, window_s, order)


def test_cli_malformed_logs_exit_2(tmp_path, capsys):
    from ehsa_jax.cli import main

    cases = {
        "empty.csv": "",
        "nocol.csv": "stroke_FL,speed\n" + "1,2\n" * 10,
        "nonnum.csv": "t,stroke_FL\n" + "".join(f"{i},1\n" for i in range(5)) + "5,abc\n" + "6,1\n" * 4,
        "nonmono.csv": "t,stroke_FL\n" + "".join(f"{i},1\n" for i in range(5)) + "3,1\n" + "".join(f"{i},1\n" for i in range(6, 10)),
    }
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        assert main(["analyse", str(tmp_path / name)]) == 2, name
        err = capsys.readouterr().err
        assert name in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
