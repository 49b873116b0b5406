"""Test configuration: a fixed, derandomised hypothesis profile so CI runs are reproducible.

``GFONET_LONG=1`` selects the ``long`` profile (more examples) for sweeps outside CI.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci", derandomize=True, max_examples=25, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.register_profile("long", max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("long" if os.environ.get("GFONET_LONG") == "1" else "ci")
