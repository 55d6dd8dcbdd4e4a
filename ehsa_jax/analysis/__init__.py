"""Analysis on top of the simulator: sensitivities, sweeps, calibration, design, logged data."""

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
from ._sensitivity import ROAD_PARAMETERS as ROAD_PARAMETERS
from ._sensitivity import DEFAULT_METRICS as DEFAULT_METRICS
from ._sensitivity import METRICS as METRICS
from ._sensitivity import MODES as MODES
from ._sensitivity import FORWARD_MAX_PARAMETERS as FORWARD_MAX_PARAMETERS
from ._sensitivity import parameter_names as parameter_names
from ._sensitivity import metric_points as metric_points
from ._sensitivity import SensitivityResult as SensitivityResult
from ._sensitivity import sensitivity as sensitivity
from ._sensitivity import OneAtATimeResult as OneAtATimeResult
from ._sensitivity import one_at_a_time as one_at_a_time
from ._sensitivity import CalibrationResult as CalibrationResult
from ._sensitivity import calibrate as calibrate
