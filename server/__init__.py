"""The server side: the 60 Hz pair loop and everything around it.

Subpackages by concern: ``app`` (the process entry points: the CLI, ``cmd_*``, the simulator
node, process start-up), ``live`` (the 60 Hz loop: the loop itself, operator inputs, the robot
links, the rate), ``pair`` (the pair's tick, ``PairController``, and its tunables), ``runs``
(the same tick in-process over plants: scenarios, physics runs, figures), ``net`` (the Zenoh
transport, keys and the ACL), ``record`` (MCAP recording and replay), ``bench`` (the
``tandem bench`` commands) and ``console`` (the Viser operator console). Above ``robots`` and
``controller``; nothing below imports it.
"""

from pathlib import Path

ROOT_DIR = Path(__file__).resolve().parents[1]      # the checkout: assets/, recordings/
ASSETS_DIR = ROOT_DIR / "assets"
