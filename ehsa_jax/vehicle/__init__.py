"""Vehicle parameters, the corner model, the equations of motion, linear matrices, TOML files."""

from ._vehicle import GRAVITY as GRAVITY
from ._vehicle import FULL_CORNERS as FULL_CORNERS
from ._vehicle import FullCar as FullCar
from ._vehicle import QuarterCar as QuarterCar
from ._vehicle import Vehicle as Vehicle
from ._vehicle import check_vehicle as check_vehicle
from ._vehicle import CornerModel as CornerModel
from ._vehicle import corner_model as corner_model
from ._vehicle import PointMetrics as PointMetrics
from ._vehicle import ride_forces as ride_forces
from ._vehicle import ride_accelerations as ride_accelerations
from ._vehicle import stored_energy as stored_energy
from ._vehicle import static_equilibrium as static_equilibrium
from ._vehicle import linear_matrices as linear_matrices
from ._vehicle import equilibrium as equilibrium
from ._vehicle import vehicle_from_dict as vehicle_from_dict
from ._vehicle import PRESETS as PRESETS
from ._vehicle import preset_text as preset_text
from ._vehicle import load_vehicle as load_vehicle
from ._vehicle import sunswift_vii as sunswift_vii
from ._state import RideState as RideState
from ._state import body_wheel as body_wheel
