"""One closed-loop run in SUMO: the road, the traffic, the start, the loop and its records.

Owns everything that happens while a simulation runs: the network (``network``), the background
traffic and its pre-run (``traffic``, ``prerun``), the start of a run (``start``), the loop that
observes, plans, applies and records (``simulation``), the geometric collision check
(``safety_monitor``), the one module that talks to libsumo/traci (``sumo_adapter``), SUMO's
command line and process (``sumo_process``) and its readings as the planner's values
(``sumo_values``).

May import: ``lcplanner``, ``sumo_net``, ``runner.config`` and ``runner.results``; never
``runner.batch``, ``runner.views`` or the command line (tests/test_imports.py).
"""
