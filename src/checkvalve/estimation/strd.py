"""The NIST Statistical Reference Datasets for nonlinear regression: file reader and models.

Used to validate :func:`checkvalve.estimation.fit_curve` against certified values (tests and the
benchmark read the files from wherever they are kept; nothing here ships data). The log relative
error of an estimate against its certified value, ``LRE = -log10(|est - cert| / |cert|)``, counts the
digits that agree (capped at 11, the digits NIST certifies).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["StrdProblem", "read_strd", "STRD_MODELS", "log_relative_error"]


def _nelson(x, b):
    return b[0] - b[1] * x[:, 0] * np.exp(-b[2] * x[:, 1])


#: model(x, b) for each problem, as stated in the file headers (Nelson: for log(y)).
STRD_MODELS = {
    "Misra1a": lambda x, b: b[0] * (1 - np.exp(-b[1] * x)),
    "Chwirut2": lambda x, b: np.exp(-b[0] * x) / (b[1] + b[2] * x),
    "Chwirut1": lambda x, b: np.exp(-b[0] * x) / (b[1] + b[2] * x),
    "Lanczos3": lambda x, b: b[0] * np.exp(-b[1] * x) + b[2] * np.exp(-b[3] * x) + b[4] * np.exp(-b[5] * x),
    "Gauss1": lambda x, b: (
        b[0] * np.exp(-b[1] * x)
        + b[2] * np.exp(-((x - b[3]) ** 2) / b[4] ** 2)
        + b[5] * np.exp(-((x - b[6]) ** 2) / b[7] ** 2)
    ),
    "Gauss2": lambda x, b: (
        b[0] * np.exp(-b[1] * x)
        + b[2] * np.exp(-((x - b[3]) ** 2) / b[4] ** 2)
        + b[5] * np.exp(-((x - b[6]) ** 2) / b[7] ** 2)
    ),
    "DanWood": lambda x, b: b[0] * x ** b[1],
    "Misra1b": lambda x, b: b[0] * (1 - (1 + b[1] * x / 2) ** (-2)),
    "Kirby2": lambda x, b: (b[0] + b[1] * x + b[2] * x**2) / (1 + b[3] * x + b[4] * x**2),
    "Hahn1": lambda x, b: (b[0] + b[1] * x + b[2] * x**2 + b[3] * x**3) / (1 + b[4] * x + b[5] * x**2 + b[6] * x**3),
    "Nelson": _nelson,
    "MGH17": lambda x, b: b[0] + b[1] * np.exp(-x * b[3]) + b[2] * np.exp(-x * b[4]),
    "Lanczos1": lambda x, b: b[0] * np.exp(-b[1] * x) + b[2] * np.exp(-b[3] * x) + b[4] * np.exp(-b[5] * x),
    "Lanczos2": lambda x, b: b[0] * np.exp(-b[1] * x) + b[2] * np.exp(-b[3] * x) + b[4] * np.exp(-b[5] * x),
    "Gauss3": lambda x, b: (
        b[0] * np.exp(-b[1] * x)
        + b[2] * np.exp(-((x - b[3]) ** 2) / b[4] ** 2)
        + b[5] * np.exp(-((x - b[6]) ** 2) / b[7] ** 2)
    ),
    "Misra1c": lambda x, b: b[0] * (1 - (1 + 2 * b[1] * x) ** (-0.5)),
    "Misra1d": lambda x, b: b[0] * b[1] * x * (1 + b[1] * x) ** (-1),
    "Roszman1": lambda x, b: b[0] - b[1] * x - np.arctan(b[2] / (x - b[3])) / np.pi,
    "ENSO": lambda x, b: (
        b[0]
        + b[1] * np.cos(2 * np.pi * x / 12)
        + b[2] * np.sin(2 * np.pi * x / 12)
        + b[4] * np.cos(2 * np.pi * x / b[3])
        + b[5] * np.sin(2 * np.pi * x / b[3])
        + b[7] * np.cos(2 * np.pi * x / b[6])
        + b[8] * np.sin(2 * np.pi * x / b[6])
    ),
    "MGH09": lambda x, b: b[0] * (x**2 + x * b[1]) / (x**2 + x * b[2] + b[3]),
    "Thurber": lambda x, b: (b[0] + b[1] * x + b[2] * x**2 + b[3] * x**3) / (1 + b[4] * x + b[5] * x**2 + b[6] * x**3),
    "BoxBOD": lambda x, b: b[0] * (1 - np.exp(-b[1] * x)),
    "Rat42": lambda x, b: b[0] / (1 + np.exp(b[1] - b[2] * x)),
    "MGH10": lambda x, b: b[0] * np.exp(b[1] / (x + b[2])),
    "Eckerle4": lambda x, b: (b[0] / b[1]) * np.exp(-0.5 * ((x - b[2]) / b[1]) ** 2),
    "Rat43": lambda x, b: b[0] / ((1 + np.exp(b[1] - b[2] * x)) ** (1 / b[3])),
    "Bennett5": lambda x, b: b[0] * (b[1] + x) ** (-1 / b[2]),
}

_PARAM = re.compile(r"^\s*b(\d+)\s*=\s*(\S+)\s+(\S+)\s+(\S+)\s+(\S+)\s*$")


@dataclass(frozen=True)
class StrdProblem:
    """One certified problem: data, both starting points and the certified results.

    Parameters
    ----------
    name : str
        The problem's name, the file's stem (``"Misra1a"``); a key of :data:`STRD_MODELS`.
    x : numpy.ndarray
        Predictor, shape ``(n,)``, or ``(n, m)`` for several predictors (Nelson).
    y : numpy.ndarray
        Response, shape ``(n,)`` (``log(y)`` for Nelson).
    starts : tuple of numpy.ndarray
        NIST's two starting points ("Start 1", far; "Start 2", near), each of shape ``(k,)``.
    certified : numpy.ndarray
        Certified parameter values, shape ``(k,)``.
    certified_stderr : numpy.ndarray
        Certified standard errors, shape ``(k,)``.
    certified_rss : float
        Certified residual sum of squares.
    """

    name: str
    x: np.ndarray
    y: np.ndarray
    starts: tuple[np.ndarray, np.ndarray]
    certified: np.ndarray
    certified_stderr: np.ndarray
    certified_rss: float

    @property
    def model(self):
        """The problem's model ``model(x, b) -> array of len(y)``, from :data:`STRD_MODELS`."""
        return STRD_MODELS[self.name]


def read_strd(path: str | Path) -> StrdProblem:
    """Parse one StRD ``.dat`` file (Nelson's response is returned as ``log(y)``, as certified).

    Parameters
    ----------
    path : str or pathlib.Path
        A NIST StRD nonlinear-regression ``.dat`` file, named after its problem (``Misra1a.dat``).

    Returns
    -------
    StrdProblem
        The data after the last ``Data:`` line, the ``b1 = ...`` rows (both starts, certified values and
        standard errors, ordered by index) and the certified residual sum of squares.

    Raises
    ------
    OSError
        If the file cannot be read.
    StopIteration
        If the file has no ``Residual Sum of Squares`` line.
    ValueError
        If it has no ``Data:`` line or a data value is not a number.

    References
    ----------
    NIST Statistical Reference Datasets, Nonlinear Regression (https://www.itl.nist.gov/div898/strd/).
    """
    path = Path(path)
    lines = path.read_text().splitlines()
    rows = [m.groups() for m in map(_PARAM.match, lines) if m]
    rows.sort(key=lambda g: int(g[0]))
    start1, start2, cert, sd = (np.array([float(r[i]) for r in rows]) for i in range(1, 5))
    rss = next(float(line.split(":")[1]) for line in lines if line.startswith("Residual Sum of Squares"))
    header = max(i for i, line in enumerate(lines) if line.startswith("Data:"))
    data = np.array([[float(v) for v in line.split()] for line in lines[header + 1 :] if line.strip()])
    y, x = data[:, 0], (data[:, 1] if data.shape[1] == 2 else data[:, 1:])
    if path.stem == "Nelson":
        y = np.log(y)
    return StrdProblem(path.stem, x, y, (start1, start2), cert, sd, rss)


def log_relative_error(estimate, certified, cap: float = 11.0) -> np.ndarray:
    """Digits of agreement, ``-log10(|estimate - certified| / |certified|)``, capped at ``cap``.

    Parameters
    ----------
    estimate : array_like
        Estimated values.
    certified : array_like
        Certified values, broadcastable with ``estimate``.
    cap : float, optional
        The most digits counted (default 11, the digits NIST certifies).

    Returns
    -------
    numpy.ndarray
        The LRE per value, in ``[0, cap]`` where finite: ``cap`` for an exact match, 0 where the
        relative error is not finite (e.g. a certified zero with a different estimate).

    References
    ----------
    B. D. McCullough, "Assessing the reliability of statistical software: Part I", The American
    Statistician 52 (1998) 358-366 (the log relative error).
    """
    estimate = np.asarray(estimate, dtype=float)
    certified = np.asarray(certified, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        lre = -np.log10(np.abs(estimate - certified) / np.abs(certified))
    return np.where(np.isfinite(lre), np.minimum(lre, cap), np.where(estimate == certified, cap, 0.0))
