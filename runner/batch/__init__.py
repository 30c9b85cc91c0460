"""Many runs: worker processes, sweeps, criticality search and the comparison of drivers.

Owns the process pool and its forkserver (``pool``, ``forkserver``), sweep files and their
expansion (``sweep_file``), the resumable results CSV (``results_file``), ``lcsim sweep``
(``sweep``), ``lcsim search`` (``search``, its file: ``search_file``) and ``lcsim compare``'s runs
and table (``compare``).

May import: ``lcplanner``, ``runner.config``, ``runner.results`` and ``runner.sim``; never
``runner.views`` or the command line (tests/test_imports.py). Charts of batch results are drawn by
``runner.views``, which reads what this package produces.
"""
