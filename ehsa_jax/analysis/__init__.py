"""Analysis on top of the simulator: parameter paths, sensitivities, sweeps, calibration,
design, logged data."""

from ._calibration import CalibrationResult as CalibrationResult
from ._calibration import calibrate as calibrate
from ._design import VARIABLES as VARIABLES
from ._design import XI_RMS_MAX as XI_RMS_MAX
from ._design import DesignResult as DesignResult
from ._design import optimise_ehsa as optimise_ehsa
from ._logged import ROLES as ROLES
from ._logged import Log as Log
from ._logged import read_log as read_log
from ._logged import parse_log as parse_log
from ._logged import resample as resample
from ._logged import savgol_derivative as savgol_derivative
from ._logged import Analysis as Analysis
from ._logged import analyse as analyse
from ._logged import write_log as write_log
from ._parameters import DEFAULT_METRICS as DEFAULT_METRICS
from ._parameters import METRICS as METRICS
from ._parameters import ROAD_PARAMETERS as ROAD_PARAMETERS
from ._parameters import leaf_names as leaf_names
from ._parameters import metric_points as metric_points
from ._parameters import output_points as output_points
from ._parameters import parameter_names as parameter_names
from ._parameters import reduce_outputs as reduce_outputs
from ._parameters import with_factor as with_factor
from ._problem import MODES as MODES
from ._sensitivity import FORWARD_MAX_PARAMETERS as FORWARD_MAX_PARAMETERS
from ._sensitivity import SensitivityResult as SensitivityResult
from ._sensitivity import sensitivity as sensitivity
from ._sweeps import OneAtATimeResult as OneAtATimeResult
from ._sweeps import one_at_a_time as one_at_a_time
from ._trip import ROLLING_RESISTANCE as ROLLING_RESISTANCE
from ._trip import AddedMass as AddedMass
from ._trip import TripResult as TripResult
from ._trip import trip as trip
