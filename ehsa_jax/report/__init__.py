"""The report's study end to end (``ehsa-jax reproduce``): its stages and quoted numbers."""

from ._reproduce import REPORT_SPEEDS_KMH as REPORT_SPEEDS_KMH
from ._reproduce import ISO2631_WK_TABLE as ISO2631_WK_TABLE
from ._reproduce import Entry as Entry
from ._reproduce import Context as Context
from ._reproduce import Stage as Stage
from ._reproduce import run_stages as run_stages
from ._reproduce import write_report as write_report
from ._reproduce import ROAD_MAX_SEEDS as ROAD_MAX_SEEDS
from ._reproduce import CAL_SPEED_KMH as CAL_SPEED_KMH
from ._reproduce import CAL_TARGET_M_S as CAL_TARGET_M_S
from ._reproduce import REPORT_CAL_GD_M3 as REPORT_CAL_GD_M3
from ._reproduce import REPORT_CAL_POWER_W as REPORT_CAL_POWER_W
from ._reproduce import CAL_TOL as CAL_TOL
from ._reproduce import SENS_SPEED_KMH as SENS_SPEED_KMH
from ._reproduce import SENS_GD_M3 as SENS_GD_M3
from ._reproduce import SENS_MODE as SENS_MODE
from ._reproduce import DESIGN_AWZ_LIMIT as DESIGN_AWZ_LIMIT
from ._reproduce import REPORT_HARVEST_W as REPORT_HARVEST_W
from ._reproduce import STAGES as STAGES
from ._reproduce import add_parser as add_parser
from ._reproduce import cmd_reproduce as cmd_reproduce
from .._quotes import REPORT_QUOTES as REPORT_QUOTES
from .._quotes import REPORT_SWEEPS as REPORT_SWEEPS
from .._quotes import report_table10 as report_table10
