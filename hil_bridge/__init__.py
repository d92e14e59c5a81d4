"""hil_bridge: run firmware nodes against the plant over CAN, drive missions,
record the bus and inject faults."""

from hil_bridge.errors import HilError

__all__ = ["HilError"]
__version__ = "0.1.0"
