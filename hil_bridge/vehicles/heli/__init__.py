"""The WITAS helicopter (``docs/helicopter.md``).

* :mod:`.fcl`: FCL mission files, checked with the firmware's grammar and envelope;
* ISO-TP over classic CAN, driven by lockstep ticks: the shared :mod:`hil_bridge.isotp`;
* :mod:`.mission`: the lockstep host script and the flight's analysis;
  :mod:`.plots`: its pictures;
* :mod:`.kind`: the ``heli`` kind (``hil run heli-mission``);
* :mod:`.faults`: its fault checks; :mod:`.bench`: ``hil bench heli``.
"""
