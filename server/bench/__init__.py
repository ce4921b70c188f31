"""The ``tandem bench`` commands: ``mpc``, ``sim``, ``transport``, ``console``, ``cut``,
``physics``. Each prints its numbers and writes a JSON; none is a test."""
