"""``ehsa-jax vehicle`` (the preset as a TOML template, a file's summary) and ``ehsa-jax wk``."""

import tomllib

import pytest

import ehsa_jax
from ehsa_jax._constants import ONE_THIRD_OCTAVE_HZ
from ehsa_jax.cli import main
from ehsa_jax.vehicle import FullCar, vehicle_from_dict

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err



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
    assert [float(r[0]) for r in rows] == list(ONE_THIRD_OCTAVE_HZ)
    assert len(rows) == 37 and rows[0][0] == "0.1" and rows[-1][0] == "400"
    one_hz = next(r for r in rows if r[0] == "1")
    for kind, text in zip(ehsa_jax.WK_KINDS, one_hz[1:]):
        assert float(text) == pytest.approx(abs(complex(ehsa_jax.wk_response(kind, 1.0))), rel=1e-3)
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == PNG_MAGIC
