"""Bad input: exit status 2 and one clear line naming the option, never a traceback.

``BAD`` is also the table of docs/validation.md (test_cli_validation_doc.py). All of these fail
before any simulation, so they run in-process through ``main``; one runs as a subprocess
(``python -m ehsa_jax.cli``) to see what a user sees.
"""

import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

import ehsa_jax
from ehsa_jax._cache import CACHE_ENV
from ehsa_jax.cli import main


def _run(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err



def make_files(d):
    """The scratch files the BAD rows name as {d}/...: broken vehicle files, a file, a 1 kHz log."""
    good = ehsa_jax.preset_text("sunswift-vii")
    (d / "malformed.toml").write_text("name = 'x'\n[geometry\nl_front = 1.0\n")
    (d / "nomass.toml").write_text(good.replace("mass = 786.0", ""))
    (d / "negative.toml").write_text(good.replace("mass = 786.0", "mass = -786.0"))
    (d / "afile").write_text("")
    # vehicle files (strict schema): the preset with one change each (file: replaced, by, encoding)
    for name, (old, new, encoding) in {
        "typo.toml": ("stroke_compression_limit = 0.05", "stroke_compresion_limit = 0.001", "utf-8"),
        "perseed.toml": ("coefficient = 4550.0", "coefficient = [4550.0, 1.0]", "utf-8"),
        "units.toml": ("mass = 786.0", 'mass = "786 kg"', "utf-8"),
        "kind.toml": ("[rear.damper.linear]", "[rear.damper.lineer]", "utf-8"),
        "latin1.toml": ("# Sunswift VII", "# Sunswift VII caf\xe9", "latin-1"),
    }.items():
        (d / name).write_bytes(good.replace(old, new, 1).encode(encoding))
    # issue 18: a supercapacitor load of negative capacitance (the preset's generator dampers); a route without segments
    (d / "capneg.toml").write_text(good + "\n[front.damper.ehsa.load.supercap]\ncapacitance = -10.0\n")
    (d / "empty.toml").write_text("")
    rows = [f"{k / 1000:.3f},{2 * math.sin(k / 7):.4f},{2 * math.cos(k / 5):.4f},16.7" for k in range(2000)]
    (d / "log.csv").write_text("t,stroke_FL [mm],stroke_FR [mm],speed\n" + "\n".join(rows) + "\n")
    # measured profiles for iri and drive: a good one (200 m at 0.1 m) and one fault each
    head = "distance_m,left_m,right_m\n"
    (d / "prof.csv").write_text(head + "".join(f"{k / 10:g},{1e-3 * math.sin(k / 10):.6f},0\n" for k in range(2000)))
    for name, body in {"prof_units.csv": "distance_mm,left_mm,right_mm\n0,0,0\n1,0,0\n",
                       "prof_dup.csv": head + "0,0,0\n0.1,0,0\n0.1,0,0\n0.2,0,0\n",
                       "prof_unsorted.csv": head + "0,0,0\n0.2,0,0\n0.1,0,0\n0.3,0,0\n",
                       "prof_gap.csv": head + "0,0,0\n0.1,0,0\n0.2,0,0\n0.4,0,0\n0.5,0,0\n",
                       "prof_nan.csv": head + "0,0,0\n0.1,nan,0\n0.2,0,0\n",
                       "bad.crg": "this is not an OpenCRG file\n",
                       "speed0.csv": "distance_m,speed_m_s\n0,0\n100,0\n"}.items():
        (d / name).write_text(body)
    return d


@pytest.fixture(scope="module")
def toml_files(tmp_path_factory):
    return make_files(tmp_path_factory.mktemp("toml"))


SIM = ["simulate", "--speed-kmh", "60", "--iso-class", "C", "--seeds", "2", "--duration", "1"]
ROAD = ["road", "--speed-kmh", "60", "--iso-class", "C", "--duration", "1", "--csv", "{d}/out.csv"]
SENS = ["sensitivity", "--speed-kmh", "60", "--iso-class", "B", "--out", "{d}/sens"]
CAL = ["calibrate", "--speed-kmh", "55.44", "--value", "0.0301"]
DES = ["design", "--speed-kmh", "60", "--iso-class", "B", "--out", "{d}/design"]
LOG = ["analyse", "{d}/log.csv"]
CUT = ["cutoff", "--out", "{d}/cut", "--speeds-kmh", "60"]
SWEEP = ["sweep", "--out", "{d}/sweep", "--iso-classes", "A"]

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
    # vehicle files (strict schema)
    (SIM + ["--vehicle", "{d}/typo.toml"], ["--vehicle", "typo.toml", "[limits]", "'stroke_compresion_limit'",
                                           "did you mean 'stroke_compression_limit'"]),
    (SIM + ["--vehicle", "{d}/perseed.toml"], ["--vehicle", "[front.damper.linear] coefficient", "(N s/m)",
                                              "a list of 2", "a single number"]),
    (SIM + ["--vehicle", "{d}/units.toml"], ["--vehicle", "[body] mass", "(kg)", "'786 kg' (a string)", "without quotes"]),
    (SIM + ["--vehicle", "{d}/kind.toml"], ["--vehicle", "[rear.damper]", "'lineer'", "did you mean 'linear'"]),
    (SIM + ["--vehicle", "{d}/latin1.toml"], ["--vehicle", "latin1.toml", "not a UTF-8 text file", "0xe9"]),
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
    (SIM + ["--json", ""], ["--json", "empty file name"]),
    (SIM + ["--seeds", "1000000000"], ["--seeds", "'1000000000'", "<= 16777216", "road seeds"]),
    (SIM + ["--corner", "rear"], ["--corner rear", "only with --model quarter"]),
    (SIM + ["--model", "quarter", "--corner", "middle"], ["--corner", "'middle'", "front"]),
    (SIM + ["--speed-kmh", "inf"], ["--speed-kmh", "'inf'", "> 0 (km/h)"]),
    (SIM + ["--duration", "1e999"], ["--duration", "'1e999'", "> 0 (s)"]),
    (SIM + ["--damper", "ehsa", "--vehicle", "{d}/capneg.toml"],
     ["--vehicle", "vehicle.damper_front.load.capacitance", "> 0", "-10"]),
    # spectral
    (["spectral", "--speed-kmh", "60", "--roughness", "16e-6", "--corner", "rear"], ["--corner rear", "--model quarter"]),
    (["spectral", "--speed-kmh", "60", "--roughness", "16e-6", "--contact-loss"], ["--contact-loss", "linear"]),
    (["spectral", "--speed-kmh", "60", "--roughness", "16e-6", "--damper", "table"], ["--damper table", "nonlinear"]),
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
    (ROAD + ["--dt", "0.3"], ["--duration", "multiple of dt = 0.3 s", "1.0"]),
    (ROAD + ["--seeds", "100000000"], ["--seeds", "'100000000'", "<= 16777216"]),
    (ROAD[:-1] + ["{d}"], ["--csv", "is a directory"]),
    (ROAD + ["--wheelbase", "1e6"], ["--wheelbase", "wheelbase", "m"]),
    # analyse
    (LOG + ["--columns", "foo=stroke_FL"], ["--columns foo=stroke_FL", "no column 'foo'", "'t'", "'stroke_FL [mm]'"]),
    (LOG + ["--columns", "stroke_FL"], ["--columns", "NAME=ROLE", "'stroke_FL'"]),
    (LOG + ["--columns", "t=t", "T=t"], ["--columns", "'T' mapped twice"]),
    (LOG + ["--rate-hz", "1"], ["--rate-hz 1", "sample rate (1000 Hz)", "alias"]),
    (LOG + ["--rate-hz", "0"], ["--rate-hz", "'0'", "a number > 0 (Hz)"]),
    (LOG + ["--rate-hz", "1e9"], ["--rate-hz: rate_hz", "1e+09 Hz"]),
    (LOG + ["--segment", "5:9"], ["--segment: segment", "5:9"]),
    (LOG + ["--seeds", "0"], ["--seeds", "'0'", "an integer >= 1", "road seeds"]),
    (LOG + ["--seeds", "4"], ["--seeds 4", "only with --calibrate"]),
    (LOG + ["--segment", "nan:1"], ["--segment", "T0 < T1", "'nan:1'"]),
    (LOG + ["--segment", "1:2:3"], ["--segment", "T0:T1", "'1:2:3'"]),
    (LOG + ["--json", "{d}/out.txt"], ["--json", ".json"]),
    (["analyse", "/dev/zero"], ["'/dev/zero'", "not a regular file"]),
    (["analyse", "{d}/missing.csv"], ["missing.csv", "cannot be read"]),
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
    (DES + ["--n-scan", "100000000"], ["--n-scan", "'100000000'", "<= 10000", "points of the scan"]),
    (DES + ["--seeds", "1000000000"], ["--seeds", "'1000000000'", "<= 16777216"]),
    (SENS + ["--sweep-seeds", "4"], ["--sweep-seeds 4", "only with --sweeps"]),
    (SENS + ["--sweeps", "fig23", "fig23"], ["--sweeps", "list each figure once"]),
    (DES + ["--ratio-range", "100:1000"], ["--ratio-range", "only with --variables transmission_ratio"]),
    (CAL + ["--max-iter", "100000000"], ["--max-iter", "'100000000'", "<= 10000", "iterations"]),
    # cutoff, sweep (checked before any chunk runs)
    (CUT + ["--max-iter", "100000000"], ["--max-iter", "'100000000'", "<= 10000"]),
    (CUT + ["--batch-size", "100000000"], ["--batch-size", "'100000000'", "<= 65536", "columns per batch"]),
    (CUT + ["--process-count", "100000"], ["--process-count", "'100000'", "<= 4096"]),
    (CUT + ["--process-index", "2", "--process-count", "2"], ["--process-index 2", "< --process-count"]),
    (CUT + ["--chunk-seeds", "0"], ["--chunk-seeds", "'0'", ">= 1"]),
    (CUT + ["--duration", "1.0005"], ["--duration", "multiple of dt"]),
    (CUT + ["--gd-start", "1e-5,2e-5"], ["--gd-start", "one value or one per speed"]),
    (SWEEP + ["--gd-range", "1e-6:1e-3:5"], ["--gd-range", "not allowed with", "--iso-classes"]),
    (["sweep", "--out", "{d}/sweep", "--gd-range", "1e-6:1e-3:100000"], ["--gd-range", "<= 10000"]),
    (["sweep", "--out", "{d}/sweep", "--roughness", "1e-5,1e-5"], ["--roughness", "distinct"]),
    (DES + ["--vehicle", "{d}/nomass.toml"], ["--vehicle", "body.mass"]),
    # waviness and seats (simulate, spectral, road)
    (SIM + ["--waviness", "4"], ["--waviness", "'4'", "[1, 3.5]"]),
    (SIM + ["--seeds", "4", "--waviness", "2.5", "--control-variate"], ["--waviness 2.5", "control variate"]),
    (SIM + ["--model", "quarter", "--seats", "driver"], ["--seats", "full car"]),
    (SIM + ["--seats", "pilot"], ["--seats", "'pilot'", "driver"]),
    (["spectral", "--speed-kmh", "60", "--roughness", "16e-6", "--damper", "linear", "--waviness", "nan"],
     ["--waviness", "'nan'", "[1, 3.5]"]),
    (ROAD + ["--waviness", "0.5"], ["--waviness", "'0.5'", "[1, 3.5]"]),
    # measured profiles: iri and drive (issue 19's list)
    (["iri", "{d}/prof_units.csv"], ["wrong units header", "distance_m,left_m,right_m"]),
    (["iri", "{d}/prof_dup.csv"], ["duplicated distance 0.1 m"]),
    (["iri", "{d}/prof_unsorted.csv"], ["distance not increasing"]),
    (["iri", "{d}/prof_gap.csv"], ["a gap in distance at 0.2 m"]),
    (["iri", "{d}/prof_nan.csv"], ["left_m is nan"]),
    (["iri", "{d}/bad.crg", "--track-width", "1.5"], ["not a readable OpenCRG file"]),
    (["drive", "{d}/prof_units.csv", "--speed-kmh", "60", "--duration", "1"], ["wrong units header"]),
    (["drive", "{d}/prof_dup.csv", "--speed-kmh", "60", "--duration", "1"], ["duplicated distance"]),
    (["drive", "{d}/prof_unsorted.csv", "--speed-kmh", "60", "--duration", "1"], ["distance not increasing"]),
    (["drive", "{d}/prof_gap.csv", "--speed-kmh", "60", "--duration", "1"], ["a gap in distance"]),
    (["drive", "{d}/prof_nan.csv", "--speed-kmh", "60", "--duration", "1"], ["left_m is nan"]),
    (["drive", "{d}/bad.crg", "--speed-kmh", "60", "--duration", "1"], ["not a readable OpenCRG file"]),
    (["drive", "{d}/prof.csv", "--speed-profile", "{d}/speed0.csv", "--duration", "1"], ["speed must be > 0 m/s"]),
    (["drive", "{d}/prof.csv", "--speed-kmh", "0", "--duration", "1"], ["--speed-kmh", "'0'", "> 0"]),
    # control-front
    (["control-front", "--speed-kmh", "60", "--iso-class", "B", "--out", "{d}/f", "--policies", "bang-bang"],
     ["--policies", "bang-bang", "skyhook"]),
    (["control-front", "--speed-kmh", "60", "--iso-class", "B", "--out", "{d}/f", "--resistance-range", "20:1"],
     ["--resistance-range", "0 < LO < HI"]),
    (["control-front", "--speed-kmh", "60", "--iso-class", "B", "--out", "{d}/f", "--policies", "skyhook", "skyhook"],
     ["--policies", "repeat"]),
    # trip (issue 18)
    (["trip", "darwin-adelaide", "--out", "{d}/trip", "--rolling-resistance", "0.5"],
     ["--rolling-resistance", "'0.5'", "[0, 0.1]"]),
    (["trip", "{d}/empty.toml", "--out", "{d}/trip"], ["ROUTE", "empty.toml", "has no segments"]),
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


def test_warmup_not_a_whole_number_of_steps(toml_files, capsys):
    """--warmup 0.0005 with dt 1e-3 must not silently become 0 s (checked before the run)."""
    rc = main(SIM + ["--warmup", "0.0005"], execute=False)
    err = capsys.readouterr().err
    assert rc == 2 and "--warmup" in err and "0.0005" in err and "multiple of dt" in err, err


def _check(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_check_validates_and_runs_nothing(tmp_path, capsys):
    """--check: the options, files and run specification are checked; nothing is computed or written."""
    rc, out, err = _check(capsys, SIM + ["--check", "--json", str(tmp_path / "x.json")])
    assert rc == 0 and err == "", err
    assert "the options are valid; nothing was run (--check)" in out and "1000 measured steps" in out
    assert "estimated memory" in out and "limit" in out
    rc, out, err = _check(capsys, ROAD[:-1] + [str(tmp_path / "r.csv"), "--check"])
    assert rc == 0 and "1001 samples" in out, (out, err)
    rc, out, err = _check(capsys, SIM + ["--check", "--corner", "rear"])
    assert rc == 2 and "--corner rear" in err
    assert list(tmp_path.iterdir()) == []


def test_every_command_has_a_check_stage(toml_files, capsys):
    """Every command validates in ``prepare`` (``main(argv, execute=False)``) without running."""
    d = str(toml_files)
    before = sorted(p.name for p in toml_files.iterdir())
    argvs = [SIM, ["spectral", "--speed-kmh", "60", "--roughness", "16e-6"], ROAD, ["vehicle", "sunswift-vii"],
             ["vehicle", d + "/negative.toml"], ["wk"], LOG, CUT, SWEEP, SENS, CAL, DES, ["reproduce", "--out", "{d}/rep"]]
    for argv in argvs:
        argv = [a.replace("{d}", d) for a in argv]
        rc = main(argv, execute=False)
        out, err = capsys.readouterr()
        assert rc == (2 if "negative.toml" in argv[-1] else 0), (argv, out, err)
    assert sorted(p.name for p in toml_files.iterdir()) == before  # nothing written


def test_write_failures_are_one_line(tmp_path, capsys, monkeypatch):
    """A failed write (disk full, no permission, a directory) is one line naming the option, exit 2;
    a device is written in place and a link through."""
    from ehsa_jax._io import write_json
    from ehsa_jax.cli._options import CliError, write_output

    with pytest.raises(CliError, match=r"--json '/dev/full': cannot write it: No space left on device \(disk full\)"):
        write_output("--json", "/dev/full", lambda p: write_json(p, {"a": 1}))
    with pytest.raises(CliError, match="--json .*: cannot write it: is a directory"):
        write_output("--json", tmp_path, lambda p: write_json(p, {"a": 1}))

    def denied(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr("os.replace", denied)
    with pytest.raises(CliError, match="cannot write it: Permission denied"):
        write_output("--json", tmp_path / "x.json", lambda p: write_json(p, {"a": 1}))
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []  # no temporary file left behind
    (tmp_path / "target.json").write_text("old")
    (tmp_path / "link.json").symlink_to("target.json")
    write_output("--json", tmp_path / "link.json", lambda p: write_json(p, {"a": 1}))
    assert (tmp_path / "link.json").is_symlink() and '"a": 1' in (tmp_path / "target.json").read_text()
    write_output("--json", "/dev/null", lambda p: write_json(p, {"a": 1}))
    assert not Path("/dev/null").is_file()
    # a new file gets the mode open() would give it (0666 less the umask), an existing one keeps its own
    mask = os.umask(0o027)
    try:
        write_output("--json", tmp_path / "new.json", lambda p: write_json(p, {"a": 1}))
    finally:
        os.umask(mask)
    assert (tmp_path / "new.json").stat().st_mode & 0o777 == 0o640
    (tmp_path / "target.json").chmod(0o604)
    write_output("--json", tmp_path / "target.json", lambda p: write_json(p, {"a": 2}))
    assert (tmp_path / "target.json").stat().st_mode & 0o777 == 0o604


def test_road_csv_to_a_full_disk_exits_2(tmp_path, capsys):
    """The whole command: ``road --csv /dev/full`` (a device: accepted, written in place) fails
    with one line and exit 2; a --plot through a link writes the link's target."""
    rc, out, err = _check(capsys, ["road", "--speed-kmh", "60", "--iso-class", "A", "--seeds", "1", "--duration", "1",
                                   "--csv", "/dev/full"])
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert lines[0] == "ehsa-jax road: error: --csv '/dev/full': cannot write it: No space left on device (disk full)"
    (tmp_path / "fig.png").symlink_to("real.png")
    rc, out, err = _check(capsys, ["road", "--speed-kmh", "60", "--iso-class", "A", "--seeds", "1", "--duration", "1",
                                   "--csv", str(tmp_path / "r.csv"), "--plot", str(tmp_path / "fig.png")])
    assert rc == 0, err
    assert (tmp_path / "fig.png").is_symlink() and (tmp_path / "real.png").read_bytes()[:4] == b"\x89PNG"
