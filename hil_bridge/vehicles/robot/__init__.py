"""The WITAS service robot: a 6R arm on a 2-axis platform with a magnet grip,
serving containers (``docs/robot.md``).

* :mod:`.cell`: the containers, slots and platform from the parameter file;
* :mod:`.rcl`: RCL mission files, checked with the firmware's grammar;
* :mod:`.mission`: the lockstep host script (upload over the shared
  :mod:`hil_bridge.isotp`, events, the operator) and the run's analysis;
  :mod:`.plots`: its pictures;
* :mod:`.nodes`: ``robot_ctrl`` as a node; :mod:`.kind`: the ``robot-move``
  kind (``hil run robot-move``);
* :mod:`.faults`: its fault checks; :mod:`.bench`: ``hil bench robot``.
"""
