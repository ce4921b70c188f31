"""The live 60 Hz server: ``loop.ServerLoop`` (the pair's tick over Zenoh, halts, e-stop,
parameter changes, resets), ``operator`` (operator inputs handed to the loop at a tick
boundary, in arrival order), ``links`` (each robot link's liveliness and freshness),
``outbox`` (the thread that publishes), ``states`` (the loop's states), ``status`` (its
ServerStatus), ``diagnostics`` (one tick's Diag) and ``rate`` (the loop clock)."""
