"""The pair's tick, shared by the live loop and the in-process runs: ``controller``
(``PairController``), ``setup`` (``Setup``, ``FixedWalk``: what the tick is configured with),
``goal_closing`` (a goal closed on the measured pose), ``references`` (the sampled ZMP
reference), ``outputs`` (``TickOutput``, ``make_command``, the Diag builders) and ``tuning``
(the one table of live tunables)."""
