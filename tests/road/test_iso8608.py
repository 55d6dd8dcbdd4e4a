"""ISO 8608 classes, IRI conversions and the report filter factor."""

import numpy as np
import pytest

from ehsa_jax import road as R

SPEED = 60 / 3.6


def test_iso_classes_and_iri():
    assert R.iso_class_gd("a") == 16e-6 and R.iso_class_gd("C") == 256e-6
    for letter, (lo, mid, hi) in R.ISO_CLASSES.items():
        assert R.classify(mid) == letter
        if letter != "H":
            assert np.isclose(mid, np.sqrt(max(lo, hi / 4) * hi))  # geometric mean of the band
    assert R.classify(31.9e-6) == "A" and R.classify(32e-6) == "B"
    with pytest.raises(ValueError, match="iso_class"):
        R.iso_class_gd("Z")
    # IRI round trip and the report's 16x conversion (Gd(n0) = Gd(Omega0) / (2 pi n0^2))
    assert np.isclose(R.gd_from_iri(R.iri_from_gd(19.6e-6)), 19.6e-6)
    assert np.isclose(R.gd_from_iri(2.21) / 1e-6, 1 / (2 * np.pi * 0.01))


def test_report_filter_doubles_the_psd():
    # eq. (13) with unit-intensity noise: b_report^2 / b_ours^2 = 2
    _, b, _ = R.shape_filter(SPEED, 64e-6)
    b_report = 2 * np.pi * R.N0 * np.sqrt(64e-6 * SPEED)
    assert np.isclose(b_report**2 / float(b) ** 2, R.REPORT_PSD_FACTOR)
