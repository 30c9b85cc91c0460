"""Test-run settings shared by every test.

Hypothesis runs derandomized (a fixed seed per test) and without its per-example deadline, so
that the suite's outcome depends neither on chance nor on how busy the machine is; a property
that fails does so on every run, where it can be reproduced and fixed.
"""

from hypothesis import settings

settings.register_profile("lcsim", derandomize=True, deadline=None, print_blob=True)
settings.load_profile("lcsim")
