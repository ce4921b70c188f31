"""Rigid-body physics of the pair in MuJoCo: the model (``model``), the stepped pair with its
sensors and truth (``pair``), and the lockstep plant behind two ordinary bridges (``plant``).

Nothing here renders with MuJoCo (the console draws with viser), so ``MUJOCO_GL`` defaults to
``disable``: ``import mujoco`` then looks for no OpenGL context (0.08 s instead of 0.14 s of a
physics command's start-up). A ``MUJOCO_GL`` already set is kept.
"""

import os

os.environ.setdefault("MUJOCO_GL", "disable")
