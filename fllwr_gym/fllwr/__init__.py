"""The FLLWR of Yin et al. (2022), the four-legged landing and walking robot, as one package.

Its parts, from declarations to the task: ``params`` (every physical value with its unit and source, the
baseline compliance set, the paper's cases, the faults a condition may hold), ``kinematics`` (Eq. 1-15),
``hardware`` (the sensors and IDUs as the controller sees them), ``controller`` (Sec. 3-4: state switching,
trajectory and compliance planning, the stabilizer, the force distribution, composed into one tick),
``model`` (the MJCF, its index, the setters and the terrain), ``simulation`` (one landing: the loop, its
stop logic, the result, the metrics, batches and the rig), ``objectives`` (constraints and reward terms)
and ``system`` (the robot's landing system: what the env, the sweeps and the files call).
"""
