"""Figures (matplotlib, Agg backend)."""

from ._plots import WK_PLOT_RANGE_HZ as WK_PLOT_RANGE_HZ
from ._plots import PROFILE_PLOT_MAX_M as PROFILE_PLOT_MAX_M
from ._plots import welch_psd as welch_psd
from ._plots import default_nperseg as default_nperseg
from ._plots import road_psd as road_psd
from ._plots import plot_road as plot_road
from ._plots import plot_wk as plot_wk
from ._plots import plot_cutoff as plot_cutoff
from ._plots import plot_break_probability as plot_break_probability
from ._plots import plot_power_vs_roughness as plot_power_vs_roughness
from ._plots import plot_power_vs_speed as plot_power_vs_speed
from ._plots import plot_log as plot_log
from ._plots import plot_sensitivity as plot_sensitivity
from ._plots import plot_one_at_a_time as plot_one_at_a_time
from ._plots import plot_design as plot_design
