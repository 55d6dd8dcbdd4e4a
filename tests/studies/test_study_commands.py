"""The study commands ``ehsa-jax cutoff`` and ``ehsa-jax sweep`` (in process): the files they
write, resume and refusal of other arguments, and bad arguments exiting 2 with one line."""

import json

import pytest
from helpers import optimised
from study_helpers import SPEEDS

from ehsa_jax.cli import main

TINY = ["--seeds", "4", "--chunk-seeds", "4", "--duration", "5", "--float64", "--no-progress", "--batch-size", "12"]


def _main(monkeypatch, argv):
    monkeypatch.setenv("EHSA_JAX_CACHE_DIR", "off")
    with optimised():  # the studies' Monte-Carlo runs at XLA's default level (conftest.py)
        return main(argv)


def test_cli_cutoff_and_sweep_write_files(monkeypatch, capsys, tmp_path):
    rc = _main(monkeypatch, ["cutoff", "--out", str(tmp_path / "c"), "--speeds-kmh", "20,60,140", *TINY])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert "report Gd" in out and "simulations per seed and speed" in out
    for name in ("cutoff.json", "cutoff.csv", "cutoff_seeds.csv", "break_probability.csv", "cutoff.png", "break_probability.png"):
        assert (tmp_path / "c" / name).stat().st_size > 0, name
    doc = json.loads((tmp_path / "c" / "cutoff.json").read_text())
    assert doc["args"]["speeds_m_s"] == pytest.approx(list(SPEEDS), rel=1e-6) and doc["args"]["n_seeds"] == 4
    rc = _main(monkeypatch, ["sweep", "--out", str(tmp_path / "s"), "--speeds-kmh", "20,60", "--iso-classes", "A,B", *TINY])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert "fit P = k u" in out
    for name in ("sweep.json", "sweep.csv", "power_front_vs_roughness.png", "power_rear_vs_roughness.png",
                 "power_vs_speed.png", "break_probability.png"):
        assert (tmp_path / "s" / name).read_bytes()[:1], name
    lines = (tmp_path / "s" / "sweep.csv").read_text().splitlines()
    assert len(lines) == 1 + 4 and lines[0].startswith("speed_kmh,gd_m3,iso_class")
    # same arguments: resumed (nothing to compute); other arguments: refused with exit 2
    rc = _main(monkeypatch, ["sweep", "--out", str(tmp_path / "s"), "--speeds-kmh", "20,60", "--iso-classes", "A,B", *TINY])
    assert rc == 0
    capsys.readouterr()
    rc = _main(monkeypatch, ["sweep", "--out", str(tmp_path / "s"), "--speeds-kmh", "20,80", "--iso-classes", "A,B", *TINY])
    out, err = capsys.readouterr()
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "other arguments" in err
    # the control variate: another study (refused in the plain one's folder), its estimate and the plain one
    cv = ["sweep", "--speeds-kmh", "20,60", "--iso-classes", "A,B", "--control-variate", *TINY]
    assert _main(monkeypatch, cv + ["--out", str(tmp_path / "s")]) == 2 and "other arguments" in capsys.readouterr().err
    rc = _main(monkeypatch, cv + ["--out", str(tmp_path / "cv")])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert "control-variate estimate with a linear companion" in out
    head = (tmp_path / "cv" / "sweep.csv").read_text().splitlines()[0].split(",")
    assert {"power_estimate", "power_front_plain_W", "power_front_plain_sem_W"} <= set(head)


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["cutoff", "--out", "{tmp}/x", "--speeds-kmh", "20,abc"], "--speeds-kmh"),
        (["cutoff", "--out", "{tmp}/x", "--speeds-kmh", "20,20"], "distinct"),
        (["cutoff", "--out", "{tmp}/x", "--tol", "0"], "--tol"),
        (["cutoff", "--out", "{tmp}/x", "--tol", "2"], "--tol"),
        (["cutoff", "--out", "{tmp}/x", "--seeds", "0"], "--seeds"),
        (["cutoff", "--out", "{tmp}/x", "--max-iter", "1"], "--max-iter"),
        (["cutoff", "--out", "{tmp}/x", "--gd-start", "1e-5,2e-5"], "--gd-start"),
        (["cutoff", "--out", "{tmp}/x", "--process-index", "2", "--process-count", "2"], "--process-index"),
        (["cutoff", "--out", "{tmp}/file.txt"], "not a folder"),
        (["cutoff", "--out", "{tmp}/no/such/dir"], "does not exist"),
        (["cutoff"], "--out"),
        (["cutoff", "--out", "{tmp}/x", "--vehicle", "{tmp}/missing.toml"], "--vehicle"),
        (["sweep", "--out", "{tmp}/x"], "--roughness"),
        (["sweep", "--out", "{tmp}/x", "--gd-range", "1e-5:1e-6:4"], "--gd-range"),
        (["sweep", "--out", "{tmp}/x", "--iso-classes", "A,Z"], "--iso-classes"),
        (["sweep", "--out", "{tmp}/x", "--roughness", "-1e-5"], "--roughness"),
        (["sweep", "--out", "{tmp}/x", "--roughness", "1e-5", "--dt", "1", "--duration", "0.5"], "--dt"),
    ],
)
def test_cli_bad_arguments_exit_2(argv, expected, monkeypatch, capsys, tmp_path):
    (tmp_path / "file.txt").write_text("x")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    rc = _main(monkeypatch, argv)
    out, err = capsys.readouterr()
    assert rc == 2, (out, err)
    assert len(err.strip().splitlines()) == 1 and expected in err and "Traceback" not in err
    assert not (tmp_path / "x" / "chunks").exists()  # nothing was started
