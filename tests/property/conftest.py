"""The hypothesis profile of the property suite: bounded and derandomized, so that CI runs the same examples
every time and the whole suite stays within two minutes (each test sets its own ``max_examples``).

``HYPOTHESIS_PROFILE=dev`` draws fresh random examples (when hunting for bugs).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    derandomize=True,
    deadline=None,
    database=None,
    max_examples=50,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    print_blob=True,
)
settings.register_profile("dev", parent=settings.get_profile("ci"), derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
