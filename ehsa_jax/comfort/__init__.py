"""ISO 2631-1 comfort: the Wk frequency weighting, its filters and the weighted RMS a_wz."""

from ._wk import WK_KINDS as WK_KINDS
from ._wk import COMFORT_LIMIT_M_S2 as COMFORT_LIMIT_M_S2
from ._wk import COMFORT_RATINGS as COMFORT_RATINGS
from ._wk import DEFAULT_SKIP_S as DEFAULT_SKIP_S
from ._wk import wk_transfer as wk_transfer
from ._wk import wk_response as wk_response
from ._wk import WkFilter as WkFilter
from ._wk import wk_filter as wk_filter
from ._wk import SCHEMES as SCHEMES
from ._wk import DiscreteWk as DiscreteWk
from ._wk import wk_discrete as wk_discrete
from ._wk import comfort_rating as comfort_rating
from ._wk import awz_from_psd as awz_from_psd
from ._wk import weight_signal as weight_signal
from ._wk import awz_from_signal as awz_from_signal
