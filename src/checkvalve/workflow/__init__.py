"""The orchestration: calibration stages, recipes, the stage runner and its cache, the calibrated set,
prediction, executors.

- :mod:`.stages`: each calibration end to end (read, fit, write the result files) and the pump's
  predictions; what the single-purpose subcommands call.
- :mod:`.recipes`: the recipe files of ``calibration/`` read and checked, their dependency order and
  content hash.
- :mod:`.runner`: recipes run in dependency order, each result cached under its content hash.
- :mod:`.calibrated`: the calibrated parameter set and its uncertainty groups from the stages' results.
- :mod:`.prediction`: the calibrated uncertainty carried into the pump's predictions (Monte Carlo, GUM);
  :mod:`.prediction_records`: the records of its result.
- :mod:`.force_estimates`: the paper's Section 5 flow-force estimate from the traces beside the model's, and
  the stiction runs of its Figure 16 (:mod:`.figure16`).
- :mod:`.executors`: local processes or a Dask cluster, behind one ``concurrent.futures`` interface.
"""

from checkvalve.workflow.recipes import Recipe, load_recipe, load_recipes
from checkvalve.workflow.runner import RunContext, StageResult, print_progress, require_targets, run_recipes

__all__ = [
    "Recipe",
    "load_recipe",
    "load_recipes",
    "RunContext",
    "StageResult",
    "print_progress",
    "require_targets",
    "run_recipes",
]
