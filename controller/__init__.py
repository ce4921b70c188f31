"""Pure computation of the paper's control framework: numpy, scipy, DAQP, OSQP and shapely, no I/O.

Public modules (others may import any of their public names):

- ``params``: the frozen parameter dataclasses (``PairParams``, ``RobotParams``, ``MpcParams``)
  and ``check_range`` / ``check_ranges``;
- ``model``: the coupled ZMP model (eq. 2–14), ``coupled_zmp_model``, ``AXES``;
- ``mpc``: the centralized MPC (eq. 15–20), ``CentralizedController``, ``AxisReference``,
  ``ControlResult``; ``riccati`` and ``stability``: §6.2.1 and §6.4;
- ``pair_frame``: the frame in which the model holds for a turning pair;
- ``compliance`` (eq. 1, Fig. 15), ``estimation`` (eq. 29), ``frame_observer``;
- ``footsteps``, ``planner`` (its values in ``planner_types``), ``planner_refs``, ``sync_fsm``,
  ``obstacles``: the local planner and the §7 FSM; ``goal_preview`` (a goal's footsteps before
  it is sent) and ``goal_closure`` (a goal re-aimed from the measured pose);
  ``scenarios``: the §8.1 runs; ``se3``: rigid-body helpers;
- ``world`` (a room: bounds and named obstacles), ``footprint`` (both robots and the object)
  and ``global_planner`` (its walk, check, guide, search and improvement in
  ``global_planner_*``): Fig. 3's global planner.

``prediction``, ``qp``, ``qp_daqp`` and ``qp_reference`` are the MPC's internals (the bench uses
``qp_reference``).
"""
