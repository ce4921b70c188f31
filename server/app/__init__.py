"""The process entry points, above everything else: ``cli`` (``tandem``), one ``cmd_*`` module
per sub-command, ``sim_node`` (``tandem sim`` on Zenoh) and ``process`` (what every process does
at start-up: Zenoh and ``--secure`` options, logging, stop signals)."""
