"""The pair's tick, shared by the live loop and the in-process runs: ``controller``
(``PairController``, ``Setup``, ``FixedWalk``), ``outputs`` (``TickOutput``, ``make_command``,
the Diag builders) and ``tuning`` (the one table of live tunables)."""
