"""``ehsa-jax calibrate`` and ``ehsa-jax design`` through ``main`` on tiny cases (2 road seeds,
1-s runs): the JSON they write, the numbers they print, and the bad input that needs the
simulator to be found (exit 2, one line). Each command runs once (module fixtures).
"""

import contextlib
import io
import json
import re

import pytest

from ehsa_jax._format import format_pm
from ehsa_jax.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TINY = ["--seeds", "2", "--duration", "1", "--warmup", "0.5"]


def _main(argv):
    """main with stdout and stderr captured: (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def _png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 10_000, (path, len(data))


# --------------------------------------------------------------------------------------
# calibrate


@pytest.fixture(scope="module")
def calibration(tmp_path_factory):
    path = tmp_path_factory.mktemp("cal") / "cal.json"
    argv = ["calibrate", "--speed-kmh", "55.44", "--target", "damper_velocity_rms_m_s", "--corner", "front",
            "--value", "0.03", *TINY, "--tol", "1e-3", "--json", str(path)]
    rc, stdout, stderr = _main(argv)
    assert rc == 0, stderr
    return path, stdout


def test_calibrate_prints_the_json_numbers(calibration):
    path, stdout = calibration
    doc = json.loads(path.read_text())
    assert doc["metric"] == "damper_velocity_rms_m_s" and doc["point"] == "front" and doc["target"] == 0.03
    assert abs(doc["simulated"] / 0.03 - 1) < 1e-3 and doc["gd_sem_m3"] > 0 and doc["iterations"] >= 1
    assert doc["cli"]["speed_kmh"] == 55.44 and doc["inputs"]["speed_m_s"] == pytest.approx(55.44 / 3.6)
    m = re.search(r"^Gd\(n0\)\s+(\S+) m\^3 ± (\S+) .*class (\w)$", stdout, re.MULTILINE)
    assert m, stdout
    assert float(m.group(1)) == pytest.approx(doc["gd_m3"], rel=1e-5)
    assert float(m.group(2)) == pytest.approx(doc["gd_sem_m3"], rel=1e-2) and m.group(3) == doc["iso_class"]
    m = re.search(r"^simulated\s+(\S+) ± (\S+) m/s \(target 0.03\)", stdout, re.MULTILINE)
    assert m and float(m.group(1)) == pytest.approx(doc["simulated"], rel=1e-5)
    assert re.search(rf"^iterations {doc['iterations']} ", stdout, re.MULTILINE)
    for axle in ("front", "rear"):
        p = doc["predicted"][f"power_mean_W[{axle}]"]
        assert f"{axle} axle: mean power per damper {format_pm(p['mean'], p['sem'])} W" in stdout
        assert p["mean"] > 0


# --------------------------------------------------------------------------------------
# design


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    out = tmp_path_factory.mktemp("design") / "run"
    argv = ["design", "--speed-kmh", "60", "--iso-class", "A", *TINY, "--n-scan", "3", "--float32",
            "--out", str(out)]
    rc, stdout, stderr = _main(argv)
    assert rc == 0, stderr
    return out, stdout


def test_design_writes_json_png_and_prints_them(design):
    out, stdout = design
    doc = json.loads((out / "design.json").read_text())
    _png(out / "design.png")
    r = doc["optimum"]["external_resistance_ohm"]
    assert 0.05 * 0.999 <= r <= 20.0 * 1.001  # within --resistance-range (default 0.05:20 ohm)
    assert doc["inputs"]["awz_limit_m_s2"] == 1.6 and doc["inputs"]["xi_rms_max"] == pytest.approx(1 / 3)
    assert len(doc["scan"]["external_resistance_ohm"]) == 3 and doc["feasible"] is True
    assert doc["power_electrical_W"]["mean"] <= doc["power_mechanical_W"]["mean"]
    m = re.search(r"^optimum\s+external_resistance = (\S+) ohm$", stdout, re.MULTILINE)
    assert m and float(m.group(1)) == pytest.approx(r, rel=1e-5)
    pe, pm = doc["power_electrical_W"], doc["power_mechanical_W"]
    assert f"electrical {format_pm(pe['mean'], pe['sem'])} W, mechanical {format_pm(pm['mean'], pm['sem'])} W" in stdout
    assert set(doc["constraints"]) == {"awz_m_s2[CoG]", "xi_rms[front]", "xi_rms[rear]"}
    for k, c in doc["constraints"].items():
        m = re.search(rf"^constraint  {re.escape(k)} = (\S+) ± \S+ \S+, limit (\S+) \((ok|BROKEN)", stdout, re.MULTILINE)
        assert m, k
        assert float(m.group(1)) == pytest.approx(c["value"], rel=1e-3)
        assert float(m.group(2)) == pytest.approx(c["limit"], rel=1e-3) and m.group(3) == "ok"


# --------------------------------------------------------------------------------------
# bad input that needs the simulator (the parse-level ones are in tests/test_cli.py's BAD
# table, which docs/validation.md lists)


def _one_line_error(rc, stderr, *expected):
    assert rc == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0] and "Traceback" not in stderr, stderr
    for text in expected:
        assert text in lines[0], (text, lines[0])


def test_design_without_a_feasible_resistance_exits_2(design, tmp_path):
    out = tmp_path / "never"
    rc, _, stderr = _main(["design", "--speed-kmh", "60", "--iso-class", "A", *TINY, "--n-scan", "3", "--float32",
                           "--xi-rms-max", "0.001", "--out", str(out)])
    _one_line_error(rc, stderr, "no external resistance", "xi_rms")
    assert not out.exists()


def test_calibrate_that_cannot_converge_exits_2(calibration):
    rc, _, stderr = _main(["calibrate", "--speed-kmh", "55.44", "--value", "0.03", *TINY, "--tol", "1e-3",
                           "--max-iter", "1", "--gd0", "1e-3"])
    _one_line_error(rc, stderr, "ehsa-jax calibrate: error:", "did not converge", "max_iter = 1")
