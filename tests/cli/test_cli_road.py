"""``ehsa-jax road`` (CSV columns, the generator's profile, the rear delay, the figure) and the
Welch PSD behind its figure and printout."""

import jax
import numpy as np
import pytest

import ehsa_jax
from ehsa_jax.cli import main
from ehsa_jax.plots import default_nperseg, road_psd, welch_psd
from ehsa_jax.road import iso_class_gd

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run(capsys, argv):
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err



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
