"""Damper force laws: linear, dynamometer tables, generator (EHSA) dampers."""

from ._dampers import SUNSWIFT_FRONT_TABLE as SUNSWIFT_FRONT_TABLE
from ._dampers import SUNSWIFT_REAR_TABLE as SUNSWIFT_REAR_TABLE
from ._dampers import SUNSWIFT_FRONT_LINEAR as SUNSWIFT_FRONT_LINEAR
from ._dampers import SUNSWIFT_REAR_LINEAR as SUNSWIFT_REAR_LINEAR
from ._dampers import AbstractDamper as AbstractDamper
from ._dampers import LinearDamper as LinearDamper
from ._dampers import TableDamper as TableDamper
from ._dampers import HingeDamper as HingeDamper
from ._dampers import GeneratorDamper as GeneratorDamper
from ._dampers import sunswift_table as sunswift_table
from ._dampers import sunswift_linear as sunswift_linear
from ._dampers import sunswift_generator as sunswift_generator
from ._dampers import DAMPER_KINDS as DAMPER_KINDS
from ._dampers import sunswift_damper as sunswift_damper
