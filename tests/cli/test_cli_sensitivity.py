"""``ehsa-jax sensitivity`` through ``main`` on a tiny case (2 road seeds, 1-s runs) with two of
the report's sweeps (one table-damper, one linear-damper figure): the files it writes parse,
the figures are drawn, the printed numbers are the JSON's. One run (module fixture).
"""

import contextlib
import csv
import io
import json
import math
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
