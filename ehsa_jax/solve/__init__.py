"""Time integration: the RK4 solvers."""

from ._rk4 import RK4 as RK4
from ._rk4 import MonitoredRK4 as MonitoredRK4
