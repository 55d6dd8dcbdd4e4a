"""ehsa-jax: a JAX-differentiable, vectorised simulator of vehicle ride dynamics for studying
energy-harvesting shock absorbers (EHSA)."""

from .comfort import COMFORT_LIMIT_M_S2, WK_KINDS, DiscreteWk, WkFilter, comfort_rating, wk_discrete, wk_filter, wk_response
from .design import DesignResult, optimise_ehsa
from .dampers import GeneratorDamper, LinearDamper, TableDamper, sunswift_damper
from .gradients import (
    CalibrationResult,
    OneAtATimeResult,
    SensitivityResult,
    calibrate,
    one_at_a_time,
    parameter_names,
    sensitivity,
)
from .road import ISO_CLASSES, N0, classify, gd_from_iri, iri_from_gd, iso_class_gd, iso_psd, profile
from .simulate import SimResult, simulate
from .solver import RK4
from .spectral import SpectralResult, spectral, spectral_metrics
from .validate import InputError
from .vehicle import FullCar, QuarterCar, load_vehicle, preset_text, static_equilibrium, sunswift_vii

__version__ = "0.1.0"


def kmh(speed_kmh):
    """Convert km/h to m/s (the API is SI; km/h is for the command line)."""
    return speed_kmh / 3.6
