"""``ehsa-jax simulate`` through ``main`` on tiny runs (2 seeds, 1 s): the JSON it writes, the
table it prints. The compiled programs come from the session's compilation cache."""

import json
import math

import pytest

import ehsa_jax
from ehsa_jax.cli import main
from ehsa_jax.road import classify, iso_class_gd

CORNERS = ["FL", "FR", "RL", "RR"]
AWZ_POINTS = ["CoG", "FL", "FR", "RL", "RR"]
SMALL = ["--seeds", "2", "--duration", "1", "--warmup", "0.5"]


def _run(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def _check_summary(block, points):
    assert list(block) == points
    for p in points:
        assert set(block[p]) == {"mean", "sem"}
        assert math.isfinite(block[p]["mean"]) and block[p]["sem"] >= 0.0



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
