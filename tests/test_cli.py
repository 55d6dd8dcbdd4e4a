"""Tests of the ``ehsa-jax`` command line tool (ehsa_jax.cli) and its figures (ehsa_jax.plots).

Runs are tiny (1 s of road, 2 seeds); the two simulate runs compile once each (a few s).
"""

import json
import math
import os
import subprocess
import sys
import tomllib

import jax
import numpy as np
import pytest

import ehsa_jax
from ehsa_jax.cli import _main as cli
from ehsa_jax.plots._plots import default_nperseg, road_psd, welch_psd
from ehsa_jax.road import ISO_CLASSES, classify, iso_class_gd
from ehsa_jax.vehicle import FullCar, vehicle_from_dict

CORNERS = ["FL", "FR", "RL", "RR"]
AWZ_POINTS = ["CoG", "FL", "FR", "RL", "RR"]
SMALL = ["--seeds", "2", "--duration", "1", "--warmup", "0.5"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module", autouse=True)
def _private_compilation_cache(tmp_path_factory):
    """The CLI turns on JAX's persistent cache: point it at a temporary directory and put the
    JAX settings back afterwards, so the tests leave nothing in ~/.cache."""
    keys = ("jax_compilation_cache_dir", "jax_persistent_cache_min_compile_time_secs")
    saved = {k: getattr(jax.config, k) for k in keys}
    old_env = os.environ.get(cli.CACHE_ENV)
    cache = tmp_path_factory.mktemp("jax-cache")
    os.environ[cli.CACHE_ENV] = str(cache)
    yield cache
    if old_env is None:
        os.environ.pop(cli.CACHE_ENV, None)
    else:
        os.environ[cli.CACHE_ENV] = old_env
    for k, v in saved.items():
        jax.config.update(k, v)


def _run(capsys, argv):
    rc = cli.main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def _check_summary(block, points):
    assert list(block) == points
    for p in points:
        assert set(block[p]) == {"mean", "sem"}
        assert math.isfinite(block[p]["mean"]) and block[p]["sem"] >= 0.0


# --------------------------------------------------------------------------------------
# simulate


def test_simulate_full_car_json(tmp_path, capsys):
    out_json = tmp_path / "run.json"
    out_json.write_text("old contents")  # replaced atomically
    argv = ["simulate", "--speed-kmh", "60", "--iso-class", "c", *SMALL, "--seed", "3", "--json", str(out_json)]
    rc, out, err = _run(capsys, argv)
    assert rc == 0, err
    doc = json.loads(out_json.read_text())
    assert set(doc) == {"inputs", "metrics", "n_seeds", "n_failed", "first_violation_counts"}
    inp = doc["inputs"]
    assert inp["vehicle"] == "sunswift-vii" and inp["model"] == "full" and inp["damper"] == "table"
    assert inp["speed_kmh"] == 60.0 and inp["speed_m_s"] == pytest.approx(60 / 3.6)
    assert inp["gd_m3"] == pytest.approx(iso_class_gd("C")) and inp["roughness_m3"] == pytest.approx(256e-6)
    assert inp["iso_class"] == "C" and inp["iso_class_option"] == "C" and inp["corner"] is None
    assert inp["seeds"] == 2 and inp["seed"] == 3 and inp["dtype"] == "float32" and inp["wk"] == "iso2631"
    for name in ("power_mean_W", "power_rms_W", "stroke_rms_m", "xi_max"):
        _check_summary(doc["metrics"][name], CORNERS)
    _check_summary(doc["metrics"]["awz_m_s2"], AWZ_POINTS)
    assert doc["metrics"]["power_mean_W"]["FL"]["mean"] > 0.0
    assert doc["n_seeds"] == 2 and doc["n_failed"] == 0
    counts = doc["first_violation_counts"]
    assert set(counts) == {"none", "xi", "stroke", "awz"} and sum(counts.values()) == 2
    assert [p.name for p in tmp_path.iterdir()] == ["run.json"]  # no temporary file left behind
    # the table: metric rows, corner columns, comfort rating, class, failures, violations
    header = next(line for line in out.splitlines() if line.startswith("metric"))
    assert header.split()[-5:] == AWZ_POINTS
    assert any(line.startswith("power_mean_W") and "±" in line for line in out.splitlines())
    cog = doc["metrics"]["awz_m_s2"]["CoG"]["mean"]
    assert ehsa_jax.comfort_rating(cog) in out
    assert "(class C)" in out and "failed seeds (non-finite state): 0 of 2" in out
    assert "first constraint violated: " + ", ".join(f"{k} {v}" for k, v in counts.items()) in out


def test_simulate_quarter_car(tmp_path, capsys):
    out_json = tmp_path / "q.json"
    argv = ["simulate", "--model", "quarter", "--corner", "rear", "--damper", "linear", "--speed-kmh", "50",
            "--roughness", "1e-4", "--wk", "eq16", *SMALL, "--json", str(out_json)]
    rc, out, err = _run(capsys, argv)
    assert rc == 0, err
    doc = json.loads(out_json.read_text())
    for name, block in doc["metrics"].items():
        assert list(block) == ["Q"], name
    assert doc["inputs"]["model"] == "quarter" and doc["inputs"]["corner"] == "rear"
    assert doc["inputs"]["iso_class"] == classify(1e-4) == "B" and doc["inputs"]["iso_class_option"] is None
    assert doc["inputs"]["wk"] == "eq16" and doc["inputs"]["damper"] == "linear"
    assert "quarter car (rear corner)" in out


# --------------------------------------------------------------------------------------
# road


def test_road_csv_and_plot(tmp_path, capsys):
    csv, png = tmp_path / "road.csv", tmp_path / "road.png"
    argv = ["road", "--speed-kmh", "60", "--iso-class", "D", "--duration", "1", "--dt", "0.001",
            "--seeds", "3", "--seed", "1", "--csv", str(csv), "--plot", str(png)]
    rc, out, err = _run(capsys, argv)
    assert rc == 0, err
    lines = csv.read_text().splitlines()
    assert lines[0] == "t_s,x_m,left_m,right_m,rear_left_m,rear_right_m"
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape == (1001, 6)
    t, x = data[:, 0], data[:, 1]
    np.testing.assert_allclose(t, np.arange(1001) * 1e-3, atol=1e-12)
    np.testing.assert_allclose(x, 60 / 3.6 * t, rtol=1e-9, atol=1e-12)
    # the first seed (--seed 1) of ehsa_jax.road.profile, front wheels, in float64
    with jax.enable_x64(True):
        _, front, rear = ehsa_jax.road.profile([1], 60 / 3.6, iso_class_gd("D"), 1.0, 1e-3, 3.12)
    np.testing.assert_allclose(data[:, 2], front[0, :, 0], rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(data[:, 5], rear[1, :, 0], rtol=1e-8, atol=1e-12)
    # the rear wheel follows the front wheel of its track delayed by wheelbase / speed
    tau = 3.12 / (60 / 3.6)
    later = t >= tau
    delayed = np.interp(t[later] - tau, t, data[:, 2])
    err_delayed = np.sqrt(np.mean((data[later, 4] - delayed) ** 2))
    assert err_delayed < 0.1 * np.std(data[:, 2])
    assert err_delayed < 0.2 * np.sqrt(np.mean((data[later, 4] - data[later, 2]) ** 2))
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == PNG_MAGIC
    assert "class D" in out


def test_road_without_wheelbase_has_four_columns(tmp_path, capsys):
    csv = tmp_path / "flat.csv"
    rc, _, err = _run(capsys, ["road", "--speed-kmh", "36", "--roughness", "5e-5", "--duration", "0.5",
                               "--seeds", "1", "--wheelbase", "0", "--csv", str(csv)])
    assert rc == 0, err
    assert csv.read_text().splitlines()[0] == "t_s,x_m,left_m,right_m"
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 1], 10.0 * data[:, 0], rtol=1e-9, atol=1e-12)


# --------------------------------------------------------------------------------------
# Welch PSD


def test_welch_matches_scipy():
    scipy_signal = pytest.importorskip("scipy.signal")
    rng = np.random.default_rng(0)
    x = rng.standard_normal((3, 5000)).cumsum(axis=-1)
    for nperseg in (256, 1001):
        f, p = welch_psd(x, 200.0, nperseg)
        f_ref, p_ref = scipy_signal.welch(x, 200.0, window="hann", nperseg=nperseg, noverlap=nperseg // 2)
        np.testing.assert_allclose(f, f_ref)
        np.testing.assert_allclose(p, p_ref, rtol=1e-10, atol=1e-14 * p_ref.max())


def test_welch_white_noise_level_and_checks():
    rng = np.random.default_rng(1)
    fs, sigma = 50.0, 0.3
    x = sigma * rng.standard_normal(200_000)
    f, p = welch_psd(x, fs, 512)
    assert f[0] == 0.0 and f[-1] == pytest.approx(fs / 2)
    # one-sided density of white noise: 2 sigma^2 / fs
    assert np.mean(p[5:-5]) == pytest.approx(2 * sigma**2 / fs, rel=0.02)
    with pytest.raises(ValueError, match="nperseg"):
        welch_psd(x[:100], fs, 256)


def test_road_psd_recovers_iso_level():
    speed, gd, dt = 20.0, 1024e-6, 2e-3
    with jax.enable_x64(True):
        _, front, _ = ehsa_jax.road.profile(np.arange(4), speed, gd, 40.0, dt)
    n, g = road_psd(front, speed, dt, axis=1)
    assert n[1] == pytest.approx(1.0 / (speed * dt * default_nperseg(front.shape[1])))
    band = (n > 0.1) & (n < 2.0)
    est = np.exp(np.mean(np.log(g[band] * (n[band] / 0.1) ** 2)))
    assert est == pytest.approx(gd, rel=0.15)


# --------------------------------------------------------------------------------------
# vehicle and wk


def test_vehicle_preset_prints_valid_toml(tmp_path, capsys):
    rc, out, err = _run(capsys, ["vehicle", "sunswift-vii"])
    assert rc == 0, err
    assert out == ehsa_jax.preset_text("sunswift-vii")
    car = vehicle_from_dict(tomllib.loads(out))
    assert isinstance(car, FullCar) and float(car.wheelbase) == pytest.approx(3.12)
    # the printed TOML is a template: as a file it validates and is summarised
    path = tmp_path / "mycar.toml"
    path.write_text(out.replace("mass = 786.0", "mass = 700.0"))
    rc, out, err = _run(capsys, ["vehicle", str(path)])
    assert rc == 0, err
    assert "valid" in out and "mass 700 kg" in out and "wheelbase 3.12 m" in out
    assert "table (default), linear, ehsa" in out


def test_wk_table_and_plot(tmp_path, capsys):
    png = tmp_path / "wk.png"
    rc, out, err = _run(capsys, ["wk", "--plot", str(png)])
    assert rc == 0, err
    rows = [line.split() for line in out.splitlines() if line.strip() and line.split()[0][0].isdigit()]
    assert [float(r[0]) for r in rows] == list(cli.ONE_THIRD_OCTAVE_HZ)
    assert len(rows) == 37 and rows[0][0] == "0.1" and rows[-1][0] == "400"
    one_hz = next(r for r in rows if r[0] == "1")
    for kind, text in zip(ehsa_jax.WK_KINDS, one_hz[1:]):
        assert float(text) == pytest.approx(abs(complex(ehsa_jax.wk_response(kind, 1.0))), rel=1e-3)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == PNG_MAGIC


def test_cli_choices_match_library():
    from ehsa_jax.dampers import DAMPER_KINDS
    from ehsa_jax.vehicle import PRESETS

    assert cli.WK_CHOICES == tuple(ehsa_jax.WK_KINDS)
    assert cli.ISO_LETTERS == tuple(ISO_CLASSES)
    assert cli.DAMPER_CHOICES == tuple(DAMPER_KINDS)
    assert cli.PRESET_VEHICLES == tuple(PRESETS)


def test_format_pm():
    assert cli.format_pm(102.65, 20.0) == "103 ± 20"
    assert cli.format_pm(0.0051147, 0.00015187) == "0.00511 ± 0.00015"
    assert cli.format_pm(1.6012, 0.19) == "1.60 ± 0.19"
    assert cli.format_pm(2.5e-4, 1.2e-5) == "(2.50 ± 0.12)e-04"
    assert cli.format_pm(3.14159, 0.0) == "3.142"
    assert cli.format_pm(float("nan"), 0.1) == "n/a"


def test_compilation_cache_setting(tmp_path, monkeypatch):
    target = tmp_path / "cache" / "jax"
    monkeypatch.setenv(cli.CACHE_ENV, str(target))
    assert cli._enable_compilation_cache() == str(target)
    assert target.is_dir() and jax.config.jax_compilation_cache_dir == str(target)
    assert jax.config.jax_persistent_cache_min_compile_time_secs == cli.CACHE_MIN_COMPILE_S
    monkeypatch.setenv(cli.CACHE_ENV, "off")
    assert cli._enable_compilation_cache() is None
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv(cli.CACHE_ENV, str(blocker / "sub"))  # cannot be created: disabled
    assert cli._enable_compilation_cache() is None


def test_help_and_no_command(capsys):
    assert cli.main(["--help"]) == 0
    assert "simulate" in capsys.readouterr().out
    assert cli.main(["simulate", "--help"]) == 0
    assert "--speed-kmh" in capsys.readouterr().out
    assert cli.main([]) == 2
    assert "a command is required" in capsys.readouterr().err


# --------------------------------------------------------------------------------------
# bad input: exit status 2 and one clear line naming the option, never a traceback


@pytest.fixture(scope="module")
def toml_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("toml")
    good = ehsa_jax.preset_text("sunswift-vii")
    (d / "malformed.toml").write_text("name = 'x'\n[geometry\nl_front = 1.0\n")
    (d / "nomass.toml").write_text(good.replace("mass = 786.0", ""))
    (d / "negative.toml").write_text(good.replace("mass = 786.0", "mass = -786.0"))
    (d / "afile").write_text("")
    return d


SIM = ["simulate", "--speed-kmh", "60", "--iso-class", "C", "--seeds", "2", "--duration", "1"]
ROAD = ["road", "--speed-kmh", "60", "--iso-class", "C", "--duration", "1", "--csv", "{d}/out.csv"]
SENS = ["sensitivity", "--speed-kmh", "60", "--iso-class", "B", "--out", "{d}/sens"]
CAL = ["calibrate", "--speed-kmh", "55.44", "--value", "0.0301"]
DES = ["design", "--speed-kmh", "60", "--iso-class", "B", "--out", "{d}/design"]

BAD = [
    # simulate
    (["simulate", "--speed-kmh", "-10", "--iso-class", "C"], ["--speed-kmh", "-10", "> 0"]),
    (["simulate", "--speed-kmh", "nan", "--iso-class", "C"], ["--speed-kmh", "nan"]),
    (["simulate", "--speed-kmh", "60", "--iso-class", "Z"], ["--iso-class", "'Z'", "A, B, C"]),
    (["simulate", "--speed-kmh", "60", "--iso-class", "C", "--roughness", "1e-4"], ["--roughness", "--iso-class"]),
    (["simulate", "--speed-kmh", "60"], ["--roughness", "--iso-class", "required"]),
    (["simulate", "--speed-kmh", "60", "--roughness=-1e-4"], ["--roughness", "-1e-4", "> 0"]),
    (["simulate", "--speed-kmh", "60", "--roughness", "-1e-4"], ["--roughness", "expected one argument", "--option=VALUE"]),
    (SIM + ["--wk", "iso9999"], ["--wk", "iso9999", "iso2631"]),
    (SIM + ["--model", "half"], ["--model", "half"]),
    (SIM + ["--damper", "magic"], ["--damper", "magic"]),
    (SIM + ["--vehicle", "batmobile"], ["--vehicle", "batmobile", "sunswift-vii"]),
    (SIM + ["--vehicle", "{d}/missing.toml"], ["--vehicle", "missing.toml"]),
    (SIM + ["--vehicle", "{d}/malformed.toml"], ["--vehicle", "malformed TOML", "line 2"]),
    (SIM + ["--vehicle", "{d}/nomass.toml"], ["--vehicle", "body.mass"]),
    (SIM + ["--vehicle", "{d}/negative.toml"], ["--vehicle", "body_mass", "> 0", "-786"]),
    (SIM + ["--seeds", "0"], ["--seeds", "'0'", ">= 1"]),
    (SIM + ["--seeds", "2.5"], ["--seeds", "2.5", "integer"]),
    (SIM + ["--seed", "-1"], ["--seed", "-1"]),
    (SIM + ["--seed", str(2**32 - 1)], ["--seed", "2^32"]),
    (SIM + ["--dt", "0"], ["--dt", "'0'", "> 0"]),
    (SIM + ["--dt", "0.05"], ["--dt", "0.05", "RK4"]),
    (SIM + ["--dt", "2"], ["--dt", "--duration"]),
    (SIM + ["--duration", "1.0005"], ["--duration", "1.0005", "multiple of dt"]),
    (SIM + ["--warmup", "-1"], ["--warmup", "-1", ">= 0"]),
    (SIM + ["--json", "{d}/no/such/dir/out.json"], ["--json", "does not exist"]),
    (SIM + ["--json", "{d}/afile/out.json"], ["--json", "not a directory"]),
    (SIM + ["--json", "{d}"], ["--json", "is a directory"]),
    # road
    (["road", "--speed-kmh", "0", "--iso-class", "C", "--csv", "{d}/out.csv"], ["--speed-kmh", "'0'", "> 0"]),
    (["road", "--speed-kmh", "60", "--iso-class", "Z", "--csv", "{d}/out.csv"], ["--iso-class", "'Z'"]),
    (["road", "--speed-kmh", "60", "--roughness", "1e-4", "--iso-class", "C", "--csv", "{d}/o.csv"], ["--iso-class", "--roughness"]),
    (["road", "--speed-kmh", "60", "--iso-class", "C"], ["--csv", "required"]),
    (ROAD + ["--seeds", "0"], ["--seeds", ">= 1"]),
    (ROAD + ["--dt", "0"], ["--dt", "> 0"]),
    (ROAD + ["--wheelbase", "-3"], ["--wheelbase", "-3", ">= 0"]),
    (ROAD + ["--vehicle", "batmobile"], ["--vehicle", "batmobile"]),
    (ROAD + ["--vehicle", "{d}/nomass.toml"], ["--vehicle", "body.mass"]),
    (ROAD + ["--plot", "{d}/fig.jpgx"], ["--plot", ".png"]),
    (ROAD + ["--plot", "{d}/nodir/fig.png"], ["--plot", "does not exist"]),
    (["road", "--speed-kmh", "60", "--iso-class", "C", "--csv", "{d}/nodir/out.csv"], ["--csv", "does not exist"]),
    # vehicle
    (["vehicle", "batmobile"], ["vehicle", "batmobile", "sunswift-vii"]),
    (["vehicle", "{d}/missing.toml"], ["vehicle", "missing.toml"]),
    (["vehicle", "{d}/malformed.toml"], ["malformed.toml", "malformed TOML"]),
    (["vehicle", "{d}/nomass.toml"], ["nomass.toml", "missing key body.mass"]),
    (["vehicle", "{d}/negative.toml"], ["vehicle.body_mass", "-786"]),
    (["vehicle"], ["NAME|FILE.toml", "required"]),
    # sensitivity, calibrate, design (checked before any simulation)
    (SENS + ["--gd", "1e-4"], ["--gd", "not allowed with", "--iso-class"]),
    (SENS[:-2], ["--out", "required"]),
    (SENS + ["--seeds", "1"], ["--seeds", "'1'", ">= 2"]),
    (SENS + ["--mode", "sideways"], ["--mode", "sideways", "reverse"]),
    (SENS + ["--parameters", "wings"], ["--parameters", "'wings'", "tyre_rate_front"]),
    (SENS + ["--metrics", "speed"], ["--metrics", "'speed'", "power_mean_W"]),
    (SENS + ["--sweeps", "fig99"], ["--sweeps", "fig99", "fig23"]),
    (SENS[:-1] + ["{d}/afile"], ["--out", "not a folder"]),
    (CAL[:-2], ["--value", "required"]),
    (CAL[:-1] + ["0"], ["--value", "'0'", "> 0"]),
    (CAL + ["--target", "power"], ["--target", "'power'", "damper_velocity_rms_m_s"]),
    (CAL + ["--target", "xi_rms", "--corner", "CoG"], ["--corner CoG", "xi_rms", "front, rear"]),
    (CAL + ["--tol", "0.5"], ["--tol", "'0.5'", "[1e-06, 0.1]"]),
    (CAL + ["--json", "{d}/no/such/dir/cal.json"], ["--json", "does not exist"]),
    (DES + ["--resistance-range", "20:1"], ["--resistance-range", "'20:1'", "0 < LO < HI", "ohm"]),
    (DES + ["--ratio-range", "100"], ["--ratio-range", "LO:HI", "rad/m"]),
    (DES + ["--variables", "damping"], ["--variables", "'damping'", "external_resistance"]),
    (DES + ["--awz-limit", "0"], ["--awz-limit", "'0'", "> 0"]),
    (DES + ["--n-scan", "1"], ["--n-scan", "'1'", ">= 2"]),
    (DES + ["--vehicle", "{d}/nomass.toml"], ["--vehicle", "body.mass"]),
    # wk and the top level
    (["wk", "--plot", "{d}/nodir/wk.png"], ["--plot", "does not exist"]),
    (["wk", "--plot", "{d}/wk.bmpx"], ["--plot", ".png"]),
    (["frobnicate"], ["frobnicate", "simulate"]),
]


@pytest.mark.parametrize("argv, expected", BAD, ids=[" ".join(a[:1] + a[-2:]) for a, _ in BAD])
def test_bad_input_exits_2_with_one_line(argv, expected, toml_files, capsys):
    argv = [a.replace("{d}", str(toml_files)) for a in argv]
    rc, out, err = _run(capsys, argv)
    assert rc == 2, (out, err)
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0], err
    for text in expected:
        assert text in lines[0], (text, lines[0])
    assert not (toml_files / "out.csv").exists() and not (toml_files / "out.json").exists()


def test_subprocess_bad_input_no_traceback(tmp_path):
    env = dict(os.environ, **{cli.CACHE_ENV: "off"})
    argv = [sys.executable, "-m", "ehsa_jax.cli", *SIM, "--dt", "0.05", "--json", str(tmp_path / "x.json")]
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().startswith("ehsa-jax simulate: error: --dt:") and "RK4" in proc.stderr
    assert proc.stdout == "" and not (tmp_path / "x.json").exists()
