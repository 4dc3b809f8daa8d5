"""The names the package accepts where a choice is given: the valves, the robust losses, the contact phases.

Each list has its home here, at the bottom of the layers, so that the command line's parser can offer
them without importing numpy (``calibrate`` sets the BLAS thread count before numpy is loaded). The
modules that implement them re-export them: :data:`checkvalve.model.VALVES`,
:data:`checkvalve.estimation.LOSSES`, :data:`checkvalve.estimation.contact.PHASES`.
"""

from __future__ import annotations

__all__ = ["VALVES", "LOSSES", "PHASES"]

#: the pump's two check valves, each a block of the parameter set
VALVES = ("inlet", "delivery")
#: the losses of :func:`checkvalve.estimation.fit_curve`: least squares and the robust ones (for outliers)
LOSSES = ("linear", "soft_l1", "huber")
#: which samples the contact fit takes (see :class:`checkvalve.estimation.contact.ContactSettings`)
PHASES = ("firm", "position", "all")
