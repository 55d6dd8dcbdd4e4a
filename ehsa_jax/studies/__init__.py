"""Long studies with resumable folders: the cut-off roughness study and roughness sweeps
(the report's section 7.1: Table 10, Figs. 20-22).

``_margin`` (constraint margin of a run) -> ``_search`` (per-seed root search on ln Gd) ->
``_scheduler`` (chunks of seeds, processes, the batched simulate, progress) -> ``_store``
(study folder, resume) -> ``_cutoff`` / ``_sweep`` (the studies and their results) ->
``_outputs`` (CSV, JSON, figures).
"""

from .._constants import REPORT_SPEEDS_KMH as REPORT_SPEEDS_KMH
from .._quotes import report_table10 as report_table10
from .._stats import wilson_interval as wilson_interval
from ._margin import MARGIN_TERMS as MARGIN_TERMS
from ._margin import margins as margins
from ._search import CLOSE as CLOSE
from ._search import GD_MAX_M3 as GD_MAX_M3
from ._search import GD_MIN_M3 as GD_MIN_M3
from ._search import MAX_STEP as MAX_STEP
from ._search import SLOPE0 as SLOPE0
from ._search import SLOPE_RANGE as SLOPE_RANGE
from ._search import START_GD_M3 as START_GD_M3
from ._search import START_SPEED_M_S as START_SPEED_M_S
from ._search import STATUS as STATUS
from ._search import next_log_gd as next_log_gd
from ._scheduler import simulate_columns as simulate_columns
from ._store import STUDY_VERSION as STUDY_VERSION
from ._store import StudyError as StudyError
from ._store import vehicle_signature as vehicle_signature
from ._cutoff import CutoffResult as CutoffResult
from ._cutoff import cutoff_study as cutoff_study
from ._sweep import SweepResult as SweepResult
from ._sweep import quarter_car_power as quarter_car_power
from ._sweep import sweep_study as sweep_study
from ._outputs import CUTOFF_CSV_COLUMNS as CUTOFF_CSV_COLUMNS
from ._outputs import default_probability_grid as default_probability_grid
from ._outputs import write_cutoff_outputs as write_cutoff_outputs
from ._outputs import write_sweep_outputs as write_sweep_outputs
