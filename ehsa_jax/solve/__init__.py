"""Time integration: the RK4 solvers."""

from ._rk4 import RK4 as RK4
from ._rk4 import MonitoredRK4 as MonitoredRK4
from ._spec import RunSpec as RunSpec
from ._spec import run_spec as run_spec
