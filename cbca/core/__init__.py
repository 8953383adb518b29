"""The numba core: kernels on float64 arrays (imports only numpy, numba and math).

Plugins need the fixed kernel signature: ``from cbca.core import BEHAVIOUR_SIG``.
"""

from cbca.core._jit import BEHAVIOUR_SIG, BEHAVIOUR_T, LAW_SIG, LAW_T

__all__ = ["BEHAVIOUR_SIG", "BEHAVIOUR_T", "LAW_SIG", "LAW_T"]
