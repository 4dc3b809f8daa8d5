"""checkvalve: identify, calibrate and simulate a hydraulic piston pump and its disc check valves.

The model and the measurement methods are those of the paper in ``shared/paper.txt`` (equation
numbers are cited throughout). Layers, bottom up: ``errors``, ``units``, ``physics`` ->
``parameters``, ``io`` -> ``model`` -> ``simulation`` -> ``cli``.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
