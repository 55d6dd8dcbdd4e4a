"""``ehsa-jax sensitivity``, ``calibrate`` and ``design`` (ehsa_jax.cli_design) through
``cli.main`` on tiny cases (2 road seeds, 1-2 s runs): the files they write parse, the figures
are drawn, the printed numbers are the JSON's, and bad input exits 2 with one line.

Each command runs once (module fixtures); with a private JAX compilation cache the module
takes about 1.5-2 minutes on 2 CPU cores, mostly compiling.
"""

import contextlib
import csv
import io
import json
import math
import os
import re

import jax
import pytest

from ehsa_jax.cli import _main as cli
from ehsa_jax.cli import _design as cli_design
from ehsa_jax.cli._main import format_pm

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TINY = ["--seeds", "2", "--duration", "1", "--warmup", "0.5"]


@pytest.fixture(scope="module", autouse=True)
def _private_compilation_cache(tmp_path_factory):
    """The CLI turns on JAX's persistent cache: point it at a temporary directory and put the
    JAX settings back afterwards (as tests/test_cli.py does)."""
    keys = ("jax_compilation_cache_dir", "jax_persistent_cache_min_compile_time_secs")
    saved = {k: getattr(jax.config, k) for k in keys}
    old_env = os.environ.get(cli.CACHE_ENV)
    os.environ[cli.CACHE_ENV] = str(tmp_path_factory.mktemp("jax-cache"))
    yield
    if old_env is None:
        os.environ.pop(cli.CACHE_ENV, None)
    else:
        os.environ[cli.CACHE_ENV] = old_env
    for k, v in saved.items():
        jax.config.update(k, v)


def _main(argv):
    """cli.main with stdout and stderr captured: (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(argv)
    return rc, out.getvalue(), err.getvalue()


def _png(path):
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC and len(data) > 10_000, (path, len(data))


# --------------------------------------------------------------------------------------
# sensitivity (with two of the report's sweeps: one table-damper, one linear-damper figure)


@pytest.fixture(scope="module")
def sens(tmp_path_factory):
    out = tmp_path_factory.mktemp("sens") / "run"
    argv = ["sensitivity", "--speed-kmh", "60", "--iso-class", "B", *TINY, "--parameters", "tyre_rate_front",
            "body_mass", "gd", "--out", str(out), "--sweeps", "fig25", "fig27"]
    rc, stdout, stderr = _main(argv)
    assert rc == 0, stderr
    return out, stdout


def test_sensitivity_writes_json_csv_png(sens):
    out, stdout = sens
    doc = json.loads((out / "sensitivity.json").read_text())
    assert doc["mode"] in ("forward", "reverse")  # auto: the cheaper one
    assert list(doc["parameters"]) == ["tyre_rate_front", "body_mass", "gd"]
    assert doc["parameters"]["gd"] == pytest.approx(64e-6) and doc["cli"]["iso_class"] == "B"
    assert doc["inputs"]["speed_m_s"] == pytest.approx(60 / 3.6) and doc["n_seeds"] == 2
    keys = ["power_mean_W[front]", "power_mean_W[rear]", "xi_rms[front]", "xi_rms[rear]", "awz_m_s2[CoG]",
            "awz_m_s2[front]", "awz_m_s2[rear]"]
    assert list(doc["elasticity"]) == keys == list(doc["metrics"])
    e = doc["elasticity"]["power_mean_W[front]"]
    assert 0.7 < e["tyre_rate_front"]["value"] < 1.2 and 0.8 < e["gd"]["value"] < 1.2  # P ∝ k_t, P ∝ Gd
    assert doc["elasticity"]["awz_m_s2[CoG]"]["body_mass"]["value"] < -0.5  # a ∝ 1/m
    with open(out / "sensitivity.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["parameter"] for r in rows] == ["tyre_rate_front", "body_mass", "gd"]
    for r in rows:
        for k in keys:
            assert float(r[k]) == pytest.approx(doc["elasticity"][k][r["parameter"]]["value"], rel=1e-12)
            assert float(r[k + "_sem"]) == pytest.approx(doc["elasticity"][k][r["parameter"]]["sem"], rel=1e-12)
    _png(out / "sensitivity.png")
    # the printed table is the JSON's: elasticity ± sem per parameter and output, then the values
    lines = stdout.splitlines()
    for p in ("tyre_rate_front", "body_mass", "gd"):
        line = next(ln for ln in lines if ln.startswith(p + " "))
        cells = re.findall(r"([+-]\d+\.\d+)±(\d+\.\d+)", line)
        assert len(cells) == len(keys)
        for (v, s), k in zip(cells, keys):
            assert float(v) == pytest.approx(doc["elasticity"][k][p]["value"], abs=6e-4)
            assert float(s) == pytest.approx(doc["elasticity"][k][p]["sem"], abs=6e-4)
    values = next(ln for ln in lines if ln.startswith("value ")).split()[1:]
    assert [float(v) for v in values] == pytest.approx([doc["metrics"][k]["mean"] for k in keys], rel=1e-3)


def test_sensitivity_sweeps_and_quotes(sens):
    from ehsa_jax.report import REPORT_QUOTES, REPORT_SWEEPS

    out, stdout = sens
    for fig in ("fig25", "fig27"):
        _png(out / f"{fig}.png")
        doc = json.loads((out / f"{fig}.json").read_text())
        assert doc["parameter"] == REPORT_SWEEPS[fig]["parameter"] and doc["damper"] == REPORT_SWEEPS[fig]["damper"]
        assert doc["factors"] == list(REPORT_SWEEPS[fig]["factors"])
        i0 = doc["factors"].index(1.0)
        for k, r in doc["ratio"].items():
            assert r["mean"][i0] == pytest.approx(1.0) and r["sem"][i0] == pytest.approx(0.0, abs=1e-9), k
        assert set(doc["elasticity_at_nominal"]) == set(doc["ratio"])  # the tangents are there
    assert not (out / "fig23.png").exists()  # only the figures asked for
    sweeps = json.loads((out / "sweeps.json").read_text())
    wanted = [q for q in REPORT_QUOTES if q[0] in ("fig25", "fig27")]
    assert [(q["figure"], q["factor"], q["metric"], q["point"], q["report"]) for q in sweeps["quotes"]] == \
        [tuple(q) for q in wanted]
    md = (out / "sweeps.md").read_text()
    table = [ln for ln in md.splitlines() if re.match(r"\| fig\d\d ", ln)]
    assert len(table) == len(wanted)
    for q, line in zip(sweeps["quotes"], table):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[0] == q["figure"] and float(cells[4]) == q["report"]
        assert cells[5] == format_pm(q["ours"], q["ours_sem"]) and cells[6] == format_pm(q["tangent"], q["tangent_sem"])
        assert math.isclose(q["tangent"], 1 + q["elasticity"] * (q["factor"] - 1))
        assert f"{q['figure']:<7} {q['parameter']:<26}" in stdout  # printed too
    assert "[fig25.png](fig25.png)" in md
    # the table-damper tangents reuse the main sensitivity (same seeds and step): the same numbers
    main = json.loads((out / "sensitivity.json").read_text())
    fig25 = json.loads((out / "fig25.json").read_text())
    assert fig25["elasticity_at_nominal"]["xi_rms[front]"]["value"] == pytest.approx(
        main["elasticity"]["xi_rms[front]"]["body_mass"]["value"], rel=1e-12)
    assert "sweep tangents (table dampers" not in stdout and "sweep tangents (linear dampers" in stdout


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
    m = re.search(r"^Gd\(n0\)\s+(\S+) m\^3 ± (\S+) .*class (\w)$", stdout, re.M)
    assert m, stdout
    assert float(m.group(1)) == pytest.approx(doc["gd_m3"], rel=1e-5)
    assert float(m.group(2)) == pytest.approx(doc["gd_sem_m3"], rel=1e-2) and m.group(3) == doc["iso_class"]
    m = re.search(r"^simulated\s+(\S+) ± (\S+) m/s \(target 0.03\)", stdout, re.M)
    assert m and float(m.group(1)) == pytest.approx(doc["simulated"], rel=1e-5)
    assert re.search(rf"^iterations {doc['iterations']} ", stdout, re.M)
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
    m = re.search(r"^optimum\s+external_resistance = (\S+) ohm$", stdout, re.M)
    assert m and float(m.group(1)) == pytest.approx(r, rel=1e-5)
    pe, pm = doc["power_electrical_W"], doc["power_mechanical_W"]
    assert f"electrical {format_pm(pe['mean'], pe['sem'])} W, mechanical {format_pm(pm['mean'], pm['sem'])} W" in stdout
    assert set(doc["constraints"]) == {"awz_m_s2[CoG]", "xi_rms[front]", "xi_rms[rear]"}
    for k, c in doc["constraints"].items():
        m = re.search(rf"^constraint  {re.escape(k)} = (\S+) ± \S+ \S+, limit (\S+) \((ok|BROKEN)", stdout, re.M)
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


@pytest.mark.parametrize("argv, expected", [
    (["sensitivity", "--speed-kmh", "60", "--iso-class", "B", "--out", "{d}/x", "--parameters", "damper_front.coefficient"],
     ["--parameters", "'damper_front.coefficient'", "tyre_rate_front"]),
    (["sensitivity", "--speed-kmh", "60", "--iso-class", "B", "--out", "{d}/x", "--damper", "linear", "--seeds", "1"],
     ["--seeds", ">= 2"]),
    (["calibrate", "--speed-kmh", "55", "--value", "0.03", "--target", "xi_rms", "--corner", "CoG"],
     ["--corner CoG", "front, rear"]),
    (["design", "--speed-kmh", "60", "--iso-class", "B", "--out", "{d}/x", "--resistance-range", "20:1"],
     ["--resistance-range", "0 < LO < HI"]),
])
def test_bad_input_exit_2(argv, expected, tmp_path):
    argv = [a.replace("{d}", str(tmp_path)) for a in argv]
    rc, _, stderr = _main(argv)
    _one_line_error(rc, stderr, *expected)
    assert not (tmp_path / "x").exists()


# --------------------------------------------------------------------------------------
# parser: choices, help


def test_choices_match_the_library():
    from ehsa_jax.analysis import _design as design
    from ehsa_jax.analysis import _sensitivity as gradients

    assert cli_design.METRICS == gradients.METRICS
    assert cli_design.MODES == gradients.MODES
    assert cli_design.DEFAULT_METRICS == gradients.DEFAULT_METRICS
    assert cli_design.SWEEP_FIGURES == tuple(ej.report.REPORT_SWEEPS) == tuple(cli_design.SWEEP_TITLES)
    assert cli_design.DESIGN_VARIABLES == design.VARIABLES
    assert cli_design.XI_RMS_MAX == design.XI_RMS_MAX


@pytest.mark.parametrize("command", ["sensitivity", "calibrate", "design"])
def test_every_option_states_its_default(command):
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    for action in sub._actions:
        if not action.option_strings or action.dest == "help":
            continue
        text = action.help or ""
        assert "default" in text or "required" in text or "give --" in text, (command, action.option_strings, text)
    rc, stdout, _ = _main([command, "--help"])
    assert rc == 0 and "Example: ehsa-jax " + command in " ".join(stdout.split())
