"""Vehicle TOML files: round trip and errors."""

import tomllib

import numpy as np
import pytest

import ehsa_jax as ej
from ehsa_jax.vehicle import vehicle_from_dict


def test_toml_round_trip_and_errors(tmp_path):
    data = tomllib.loads(ej.preset_text("sunswift-vii"))
    car = vehicle_from_dict(data, damper="ehsa")
    assert np.isclose(float(car.damper_front.low_speed_coefficient), 4550.0, rtol=1e-4)
    assert np.isclose(float(car.damper_rear.low_speed_coefficient), 6960.0, rtol=1e-4)
    p = tmp_path / "car.toml"
    p.write_text(ej.preset_text("sunswift-vii").replace("mass = 786.0", "mass = 500.0"))
    assert float(ej.load_vehicle(p).body_mass) == 500.0
    p.write_text(ej.preset_text("sunswift-vii").replace("pitch_inertia = 982.3", ""))
    with pytest.raises(ValueError, match="body.pitch_inertia"):
        ej.load_vehicle(p)
    p.write_text(ej.preset_text("sunswift-vii").replace("tyre_rate = 262300.0", "tyre_rate = -1.0"))
    with pytest.raises(ValueError, match="tyre_rate_front"):
        ej.load_vehicle(p)
    p.write_text("this is [ not toml")
    with pytest.raises(ValueError, match="malformed TOML"):
        ej.load_vehicle(p)
    with pytest.raises(ValueError, match="vehicle must be one of"):
        ej.load_vehicle("no-such-car")
    with pytest.raises(ValueError, match="damper must be one of"):
        ej.load_vehicle("sunswift-vii", damper="magic")
