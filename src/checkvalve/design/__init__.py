"""Optimal experiment design: what to measure next so that a fit's uncertainty shrinks where it matters.

A fit's information about its parameters (in the fit's own coordinates) is the sum over its
measurements of ``J^T J / sigma^2``; a design spends a budget of effort (bench runs, pump revolutions)
over candidate measurements so that a criterion of the total information is best:

- :mod:`checkvalve.design.optimal`: the convex design problem over the weights (cvxpy: D-, A- and
  I-optimal) and the exact design of an integer number of runs (rounding and exchanges);
- :mod:`checkvalve.design.cd`: the flow-bench runs for the Cd correlation (Eq. 27), judged by the
  predicted Cd over the Reynolds range the pump visits;
- :mod:`checkvalve.design.contact`: the rig's operating conditions for the seat and stop parameters of
  the contact fit.
"""
