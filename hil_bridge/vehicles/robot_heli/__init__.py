"""The service robot and the helicopter in one run: the robot loads the cube into
the landed helicopter's load platform (container ``h1``), the helicopter flies an
FCL mission with it and lands (``docs/robot.md``, "The helicopter as a container").

* :mod:`.kind`: the ``robot-heli`` kind (``hil run robot-heli``): both vehicles'
  nodes (their own scenarios'), one plant (model ``robot_heli``), the outputs;
* :mod:`.mission`: the host script (the robot's then the helicopter's) and the
  run's analysis; :mod:`.plots`: its pictures; :mod:`.scene`: its 3D scene
  (``hil view``, ``run.mcap``).
"""
