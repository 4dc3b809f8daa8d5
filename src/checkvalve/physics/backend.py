"""Backend-neutral elementary functions for the physics layer.

Every equation in :mod:`checkvalve.physics` is written once and must evaluate on Python floats,
numpy arrays and CasADi symbols (``SX``/``MX``/``DM``) alike. These wrappers dispatch to
:mod:`casadi` when any argument is a CasADi object and to :mod:`numpy` otherwise, so that the
physics modules never branch on the type of their inputs and never use a Python ``if`` on a value.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = [
    "is_symbolic",
    "sqrt",
    "exp",
    "expm1",
    "log",
    "sin",
    "cos",
    "tan",
    "atan",
    "tanh",
    "fabs",
    "fmax",
    "fmin",
    "if_else",
    "smooth_abs",
    "smooth_step",
]

_CASADI_TYPES = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*args) -> bool:
    """True when any argument is a CasADi object (then CasADi operations are used).

    Parameters
    ----------
    *args : float, numpy.ndarray or casadi.SX/MX/DM
        The operands of the operation about to be dispatched.

    Returns
    -------
    bool
        Whether at least one of ``args`` is a CasADi ``SX``, ``MX`` or ``DM``.
    """
    return any(isinstance(a, _CASADI_TYPES) for a in args)


def _unary(np_fun, ca_fun):
    def f(x):
        return ca_fun(x) if is_symbolic(x) else np_fun(x)

    f.__name__ = np_fun.__name__
    f.__doc__ = (
        f"Elementwise ``{np_fun.__name__}`` on floats, arrays or CasADi symbols.\n\n"
        "Parameters\n----------\n"
        "x : float, numpy.ndarray or casadi.SX/MX/DM\n    The argument.\n\n"
        "Returns\n-------\n"
        "float, numpy.ndarray or casadi.SX/MX/DM\n"
        f"    ``{np_fun.__name__}(x)``: the CasADi function when ``x`` is symbolic, else the numpy one.\n"
    )
    return f


sqrt = _unary(np.sqrt, ca.sqrt)
exp = _unary(np.exp, ca.exp)
expm1 = _unary(np.expm1, ca.expm1)
log = _unary(np.log, ca.log)
sin = _unary(np.sin, ca.sin)
cos = _unary(np.cos, ca.cos)
tan = _unary(np.tan, ca.tan)
atan = _unary(np.arctan, ca.atan)
tanh = _unary(np.tanh, ca.tanh)
fabs = _unary(np.abs, ca.fabs)


def fmax(a, b):
    """Elementwise maximum.

    Parameters
    ----------
    a, b : float, numpy.ndarray or casadi.SX/MX/DM
        The operands, broadcast against each other.

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        ``max(a, b)`` elementwise: :func:`casadi.fmax` when either operand is symbolic, else
        :func:`numpy.maximum`.
    """
    return ca.fmax(a, b) if is_symbolic(a, b) else np.maximum(a, b)


def fmin(a, b):
    """Elementwise minimum, the counterpart of :func:`fmax`.

    Parameters
    ----------
    a, b : float, numpy.ndarray or casadi.SX/MX/DM
        The operands, broadcast as in :func:`fmax`.

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        ``min(a, b)`` elementwise (:func:`casadi.fmin` or :func:`numpy.minimum`).
    """
    return ca.fmin(a, b) if is_symbolic(a, b) else np.minimum(a, b)


def if_else(cond, a, b):
    """``a`` where ``cond`` holds, else ``b`` (both branches are evaluated).

    This is the branch-free ``if`` of the physics layer: the condition is a value, not Python control
    flow, so the same expression can be traced by CasADi.

    Parameters
    ----------
    cond : bool, numpy.ndarray of bool or casadi.SX/MX/DM
        The condition, elementwise.
    a, b : float, numpy.ndarray or casadi.SX/MX/DM
        The values taken where ``cond`` is true and false respectively.

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        :func:`casadi.if_else` when any argument is symbolic, else :func:`numpy.where`.
    """
    if is_symbolic(cond, a, b):
        return ca.if_else(cond, a, b)
    return np.where(cond, a, b)


def smooth_abs(x, width):
    """``sqrt(x**2 + width**2)``: a smooth ``|x|`` whose error is at most ``width``.

    Parameters
    ----------
    x : float, numpy.ndarray or casadi.SX/MX/DM
        The argument, in any unit.
    width : float
        The smoothing width, in the unit of ``x``; must be positive.

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        The smoothed absolute value, in the unit of ``x``; never below ``width`` and differentiable at
        ``x = 0``.
    """
    return sqrt(x * x + width * width)


def smooth_step(x, width):
    """A smooth Heaviside step, ``0.5 * (1 + tanh(x / width))``; exact 0/1 for ``|x| >> width``.

    Parameters
    ----------
    x : float, numpy.ndarray or casadi.SX/MX/DM
        The argument, in any unit; the step is at ``x = 0``.
    width : float
        The transition width, in the unit of ``x``; must be non-zero.

    Returns
    -------
    float, numpy.ndarray or casadi.SX/MX/DM
        A value in ``(0, 1)`` [1], 0.5 at ``x = 0``.
    """
    return 0.5 * (1.0 + tanh(x / width))
