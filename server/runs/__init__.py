"""The pair's tick in-process over a plant: ``pair_run`` (the recovery, turn and §8.1 runners),
``plants`` (the ideal model and the kinematic simulator as plants; the physics plant lives in
``robots.physics``), ``physics_run`` (the physics scenarios) and ``figures`` (paper-style plots)."""
