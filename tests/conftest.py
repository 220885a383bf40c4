"""Test-wide settings: property tests draw the same examples on every machine (``derandomize``), so CI
on a fresh checkout sees what a developer saw. ``HYPOTHESIS_PROFILE=explore pytest`` draws new random
examples (and more of them) to hunt for failures."""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("repeatable", derandomize=True, database=None)
settings.register_profile("explore", max_examples=200)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))
