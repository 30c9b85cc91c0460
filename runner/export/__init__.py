"""Export of a finished run to the exchange formats: ``lcsim export RUN_DIR --format ...``.

Owns :mod:`.run_folder` (a run folder read back into one value, and the reference points of
the vehicles), :mod:`.openscenario` (ASAM OpenSCENARIO 1.2 and OpenDRIVE 1.7 through
``scenariogeneration``), :mod:`.commonroad` (a CommonRoad scenario, planning problem and
solution through ``commonroad-io``) and :mod:`.export_command` (the subcommand).

Built from the run folder alone (``summary.csv``, ``trace.csv``, ``neighbours.csv``,
``manoeuvres.csv``, ``scenario.toml``). May import: ``lcplanner``, ``sumo_net``,
``runner.config``, ``runner.results``, ``runner.road``, ``runner.sim`` (the network's lane
centres, and :mod:`.critical`'s runs of a batch's most critical scenarios) and
``runner.batch`` (the critical scenarios' files); never the command line
(tests/test_imports.py). Reading and writing import no SUMO (tests/runner/export). The format
libraries are extras (``pip install '.[openscenario]'``, ``'.[commonroad]'``), imported only by
the module that writes that format.
"""
