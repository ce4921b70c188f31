"""The live 60 Hz server: ``loop.ServerLoop`` (the pair's tick over Zenoh, halts, e-stop,
parameter changes), ``operator`` (operator inputs handed to the loop at a tick boundary),
``links`` (each robot link's liveliness and freshness) and ``rate`` (the loop clock)."""
