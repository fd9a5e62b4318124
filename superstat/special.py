"""Public special functions of superstat, shared with the other theory packages.

``log_gamma_ratio`` is the Gamma-function ratio that normalises every q-Gaussian
(Eq. 3.1 and the Tsallis/Barenblatt profile of nldiffusion): written as a Stirling
difference, it keeps full absolute precision where the plain ``lgamma`` difference
loses every digit (near q = 1, where the Gamma arguments are ~ 1/(q - 1)).

It is a numba ``njit`` function: callable from Python with floats and from other
numba kernels. The bindings of scipy's Boost functions that numba needs live in the
private ``superstat._special``; only what other packages may rely on is exported here.
"""

from ._special import log_gamma_ratio

__all__ = ["log_gamma_ratio"]
