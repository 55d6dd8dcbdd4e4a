"""The Wk weighting: ISO 2631-1 table, the report eqs. (16)-(17), transfer polynomials, response."""


from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ehsa_jax.comfort import (
    WK_KINDS,
    weight_signal,
    wk_filter,
    wk_response,
    wk_transfer,
)

TABLE = Path(__file__).resolve().parents[2] / "shared" / "reference" / "iso2631_wk_table.csv"
if not TABLE.exists():
    TABLE = Path("/work/shared/reference/iso2631_wk_table.csv")


REPORT = {
    "eq17": ([87.72, 1138, 11336, 5453, 5509], [1, 92.6854, 2549.83, 25969, 81057, 79783]),
    "eq16": ([50, 500], [1, 50, 1200]),
}


F_GRID = np.logspace(np.log10(0.05), np.log10(200.0), 400)


def _mag(kind, f):
    return np.abs(np.asarray(wk_response(kind, np.asarray(f, dtype=np.float64))))


def test_iso_matches_table():
    tab = np.loadtxt(TABLE, delimiter=",", comments="#", skiprows=2)
    f, wk = tab[:, 0], tab[:, 1]
    err = np.abs(_mag("iso2631", f) / wk - 1.0)
    # Measured: max 0.28 % (at 80 Hz) over 0.1-80 Hz; 0.28 % over the whole table 0.1-400 Hz.
    assert np.max(err[f <= 80.0]) < 0.01
    assert np.max(err) < 0.004


@pytest.mark.parametrize("kind", ["eq16", "eq17"])
def test_report_rational_functions(kind):
    num, den = REPORT[kind]
    s = 2j * np.pi * F_GRID
    ref = np.polyval(num, s) / np.polyval(den, s)
    np.testing.assert_allclose(np.asarray(wk_response(kind, F_GRID)), ref, rtol=1e-12)
    n2, d2 = wk_transfer(kind)
    np.testing.assert_array_equal(n2, num)
    np.testing.assert_array_equal(d2, den)


def test_iso_transfer_polynomials():
    num, den = wk_transfer("iso2631")
    assert num.dtype == den.dtype == np.float64
    assert len(num) == 6 and len(den) == 9 and den[0] == 1.0  # 5 zeros, 8 poles
    s = 2j * np.pi * F_GRID
    ref = np.asarray(wk_response("iso2631", F_GRID))
    np.testing.assert_allclose(np.polyval(num, s) / np.polyval(den, s), ref, rtol=1e-9)
    assert np.all(np.roots(den).real < 0)


def test_response_dtype_and_gradient():
    assert wk_response("iso2631", np.float32(4.0)).dtype == jnp.complex64
    assert wk_response("eq17", jnp.ones(3, jnp.float32)).dtype == jnp.complex64
    assert wk_response("iso2631", np.ones((2, 3))).shape == (2, 3)
    assert wk_response("iso2631", np.ones((2, 3))).dtype == jnp.complex128
    for kind in WK_KINDS:
        g = jax.grad(lambda f: jnp.abs(wk_response(kind, f)) ** 2)(5.0)
        h = 1e-6
        fd = (_mag(kind, 5.0 + h) ** 2 - _mag(kind, 5.0 - h) ** 2) / (2 * h)
        np.testing.assert_allclose(float(g), float(fd), rtol=1e-5)


def test_eq17_and_eq16_vs_iso():
    f_lo = np.linspace(0.2, 30.0, 3000)
    r_lo = _mag("eq17", f_lo) / _mag("iso2631", f_lo)
    # Measured: 0.964 .. 1.041 (within 4.1 %) from 0.2 to 30 Hz.
    assert np.max(np.abs(r_lo - 1.0)) < 0.05
    assert np.max(np.abs(r_lo - 1.0)) > 0.03
    f_hi = np.linspace(40.0, 80.0, 3000)
    r_hi = _mag("eq17", f_hi) / _mag("iso2631", f_hi)
    # Measured: eq17 is high by 7.97 % at 40 Hz rising monotonically to 30.9 % at 80 Hz.
    assert np.all(np.diff(r_hi) > 0)
    assert 1.075 < r_hi[0] < 1.085 and 1.305 < r_hi[-1] < 1.315
    # eq16 is much coarser: +246 % at 0.2 Hz, -36 % at 16 Hz, +22 % at 1.6-2.5 Hz.
    r16 = _mag("eq16", [0.2, 2.0, 16.0]) / _mag("iso2631", [0.2, 2.0, 16.0])
    assert r16[0] > 3.0 and r16[1] > 1.2 and r16[2] < 0.7


def test_bad_kind():
    for fn in (lambda: wk_filter("iso"), lambda: wk_response("Wk", 1.0), lambda: wk_transfer("eq15")):
        with pytest.raises(ValueError, match=r"wk.*iso2631.*eq17.*eq16"):
            fn()
    with pytest.raises(ValueError, match="wk"):
        weight_signal(np.zeros(10), 1e-3, "bad")
