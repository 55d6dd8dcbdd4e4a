"""Vehicle parameters, the corner model, the equations of motion, linear matrices, TOML files."""

from .._constants import FULL_CORNERS as FULL_CORNERS
from .._constants import GRAVITY as GRAVITY
from .._constants import PRESETS as PRESETS
from .._tyre import contact_force as contact_force
from .._tyre import linear_tyre_force as linear_tyre_force
from .._tyre import road_holding_index as road_holding_index
from .._tyre import tyre_forces as tyre_forces
from ._parameters import FullCar as FullCar
from ._parameters import QuarterCar as QuarterCar
from ._parameters import Vehicle as Vehicle
from ._parameters import check_vehicle as check_vehicle
from ._corner import CornerModel as CornerModel
from ._corner import corner_model as corner_model
from ._points import PointMetrics as PointMetrics
from ._equations import ride_forces as ride_forces
from ._equations import ride_accelerations as ride_accelerations
from ._equations import stored_energy as stored_energy
from ._equations import static_equilibrium as static_equilibrium
from ._equations import equilibrium as equilibrium
from ._linear import linear_matrices as linear_matrices
from ._toml import vehicle_from_dict as vehicle_from_dict
from ._toml import preset_text as preset_text
from ._toml import load_vehicle as load_vehicle
from ._toml import sunswift_vii as sunswift_vii
from ._state import RideState as RideState
from ._state import body_wheel as body_wheel
