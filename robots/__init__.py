"""The NAO and the robot side: model, kinematics, simulators, the bridge, and the wire layer.

Public modules: ``nao_joints`` (the joint table), ``nao_model`` (the URDF model), ``nao_pair``
(the pair's model parameters), ``kinematics`` and ``ik``, ``force_observer``, ``swing``,
``com_walker``, ``fall_detector`` (a fall from what a NAO measures), ``sim`` (the kinematic simulator; ``sim_body``, ``sim_physics``, ``sim_sensors``,
``sim_monitors``, ``sim_estimation`` are its parts), ``bridge`` (the robot-side safety and
command path), ``backends`` (mock, LoLA, NAOqi, the simulator, MuJoCo), ``physics`` (MuJoCo),
``fakes`` (the robot ends for tests), ``wire`` (messages and keys shared with the server) and
``warm_up`` (with ``kernel_build``, the kernels' ahead-of-time build). ``fk_kernels`` and
``ik_kernels`` are compiled internals of ``kinematics`` and ``ik``. Nothing here imports the server.
"""
