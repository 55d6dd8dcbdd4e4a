"""Bad input: exit status 2 and one clear line naming the option, never a traceback.

``BAD`` is also the table of docs/validation.md (test_cli_validation_doc.py). All of these fail
before any simulation, so they run in-process through ``main``; one runs as a subprocess
(``python -m ehsa_jax.cli``) to see what a user sees.
"""

import os
import subprocess
import sys

import pytest

import ehsa_jax
from ehsa_jax._cache import CACHE_ENV
from ehsa_jax.cli import main


def _run(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err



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
    env = dict(os.environ, **{CACHE_ENV: "off"})
    argv = [sys.executable, "-m", "ehsa_jax.cli", *SIM, "--dt", "0.05", "--json", str(tmp_path / "x.json")]
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().startswith("ehsa-jax simulate: error: --dt:") and "RK4" in proc.stderr
    assert proc.stdout == "" and not (tmp_path / "x.json").exists()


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
def test_gradient_commands_bad_input_exit_2(argv, expected, tmp_path, capsys):
    argv = [a.replace("{d}", str(tmp_path)) for a in argv]
    rc, _, err = _run(capsys, argv)
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "error:" in lines[0] and "Traceback" not in err, err
    for text in expected:
        assert text in lines[0], (text, lines[0])
    assert not (tmp_path / "x").exists()
