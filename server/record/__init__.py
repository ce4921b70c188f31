"""Recording and replay: ``recorder`` (MCAP writer, ``ZenohRecorder``), ``replay`` (validating
reader, play head), ``mcap_io`` (the format's constants and scanning) and ``replay_export``."""
