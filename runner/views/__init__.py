"""Pictures: the paper's figures, the order study, sweep and search charts, animations, sumo-gui.

Owns matplotlib's setup and the house colours (``charts``), ``lcsim figures`` (``figures``,
``order_study``), ``lcsim plot`` (``plots``, ``search_plots``), ``lcsim animate`` (``animate``; its
GIF and MP4 files: ``video``) and the sumo-gui view of a running simulation (``gui``). Views consume
finished results (CSV files, run folders, planner values); only ``gui`` draws into a running SUMO,
through the view object that the command line hands to ``runner.sim.simulation.run_scenario``.

May import: ``lcplanner``, ``runner.config``, ``runner.results``, ``runner.sim`` and
``runner.batch``; never the command line (tests/test_imports.py).
"""
