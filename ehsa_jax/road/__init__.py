"""Road input: ISO 8608 roughness classes, the road noise and the profile generator."""

from .._constants import DEFAULT_CUTOFF as DEFAULT_CUTOFF
from .._constants import ISO_CLASSES as ISO_CLASSES
from .._constants import N0 as N0
from ._iso8608 import REPORT_PSD_FACTOR as REPORT_PSD_FACTOR
from ._iso8608 import iso_class_gd as iso_class_gd
from ._iso8608 import classify as classify
from ._iso8608 import gd_from_iri as gd_from_iri
from ._iso8608 import iri_from_gd as iri_from_gd
from ._iso8608 import iso_psd as iso_psd
from ._iso8608 import filter_psd as filter_psd
from ._iso8608 import shape_filter as shape_filter
from ._iso8608 import road_velocity_intensity as road_velocity_intensity
from ._noise import seed_keys as seed_keys
from ._envelope import contact_patch_mean as contact_patch_mean
from ._generator import RoadState as RoadState
from ._generator import Road as Road
from ._generator import history_length as history_length
from ._generator import envelope_steps as envelope_steps
from ._generator import profile as profile
from ._route import ROUTES as ROUTES
from ._route import Route as Route
from ._route import Segment as Segment
from ._route import read_route as read_route
from ._route import route_from_dict as route_from_dict
