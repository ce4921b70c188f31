"""Rigid-body physics of the pair in MuJoCo: the model (``model``), the stepped pair with its
sensors and truth (``pair``), and the lockstep plant behind two ordinary bridges (``plant``)."""
