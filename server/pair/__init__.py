"""The pair's tick, shared by the live loop and the in-process runs: ``controller``
(``PairController``, ``Setup``, ``FixedWalk``), ``goal_closing`` (a goal closed on the
measured pose), ``references`` (the sampled ZMP reference), ``outputs`` (``TickOutput``, ``make_command``,
the Diag builders) and ``tuning`` (the one table of live tunables)."""
