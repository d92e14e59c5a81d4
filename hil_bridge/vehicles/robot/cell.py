"""The service robot's cell as the host knows it, from the parameter file the
plant and ``robot_ctrl`` read (``plant/params/service_robot.params``): the
containers, their slots (the contract's slot formula), the platform's travel
and where the load starts.

Slot ``k`` (1-based) of container ``c``: centre at
``ref + Rz(yaw) * (slot_d + (k-1) * slot_s, 0, 0)`` at height ``floor_z``; the
load rests with its centre ``size/2`` above it; the grip target is the load's
top face centre, grip pointing straight down, grip yaw = container yaw. This
is the Python side of that formula (the C side is ``robot_ctrl``'s; a test
compares them through ``robot_ctrl --print-slots``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from hil_bridge import params
from hil_bridge.paths import REPO

#: the parameter file of the cell (plant, robot_ctrl and host read the same)
PARAMS = REPO / "plant" / "params" / "service_robot.params"
#: the containers' sections, in order: ``c1`` is ``[container1]``
CONTAINER_SECTIONS = ("container1", "container2")
#: a file of the combined plant (``plant/params/robot_heli.params``) names the cell's
#: own file here (relative to itself) and adds the helicopter's containers ``[h1]``, ...
PARTS_SECTION, PARTS_ROBOT = "parts", "robot"
#: the helicopter's containers: section ``h1`` is container ``h1`` (robot_ctrl's
#: ``rc_params.c`` reads the same, at most its RC_N_CONTAINERS in all)
HELI_PREFIX = "h"


@dataclass(frozen=True)
class Container:
    """One container (an open box: top and front wall missing)."""

    name: str  # "c1"
    x: float
    y: float
    yaw: float  # rad
    size_x: float
    size_y: float
    size_z: float
    wall: float
    floor_z: float
    slot_count: int
    slot_s: float
    slot_d: float
    park_x: float
    park_y: float

    def slot_centre(self, k: int) -> tuple[float, float, float]:
        """Centre of slot ``k`` (1-based) on the container's floor (world, m)."""
        r = self.slot_d + (k - 1) * self.slot_s
        return (self.x + math.cos(self.yaw) * r, self.y + math.sin(self.yaw) * r, self.floor_z)


@dataclass(frozen=True)
class Cell:
    """The containers, the load and the platform of one parameter file."""

    path: Path
    containers: tuple[Container, ...]
    load_size: float
    start_container: int  # 1-based
    start_slot: int  # 1-based
    #: the arm joints' travel ``[joint1..6] q_min, q_max`` (rad)
    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    #: the file the robot's own sections (arm, platform, grip) are in: ``path``, or the
    #: one a combined file names in ``[parts] robot``
    robot_path: Path | None = None

    def container(self, name: str) -> Container | None:
        """The container called ``name`` (``c1``), or None."""
        return next((c for c in self.containers if c.name == name), None)

    def load_rest(self, c: str, k: int) -> tuple[float, float, float]:
        """Where the load's centre rests in slot ``k`` of ``c`` (world, m)."""
        cont = self.container(c)
        assert cont is not None
        x, y, z = cont.slot_centre(k)
        return (x, y, z + self.load_size / 2)

    def grip_target(self, c: str, k: int) -> tuple[float, float, float, float]:
        """The grip target of slot ``k`` of ``c``: the load's top face centre
        (x, y, z, m) and the grip's yaw (rad, the container's)."""
        cont = self.container(c)
        assert cont is not None
        x, y, z = cont.slot_centre(k)
        return (x, y, z + self.load_size, cont.yaw)

    def slots(self) -> list[tuple[str, int, tuple[float, float, float]]]:
        """Every slot: (container, k, centre on its floor)."""
        return [(c.name, k, c.slot_centre(k)) for c in self.containers
                for k in range(1, c.slot_count + 1)]


def load(path: Path | str = PARAMS) -> Cell:
    """The cell of a parameter file.

    :raises ConfigError: a missing key or a wrong unit (file:line: field: ...).
    """
    top = params.load(path)
    pf, robot_path, heli = top, Path(path), []
    if top.has(PARTS_SECTION, PARTS_ROBOT):
        robot_path = Path(path).parent / top.get_text(PARTS_SECTION, PARTS_ROBOT)
        pf = params.load(robot_path)
        k = 1
        while top.has(f"{HELI_PREFIX}{k}", "x"):
            heli.append(_container(top, f"{HELI_PREFIX}{k}", f"{HELI_PREFIX}{k}"))
            k += 1
    conts = [_container(pf, sec, f"c{i}") for i, sec in enumerate(CONTAINER_SECTIONS, 1)]
    conts += heli
    start_c = pf.get_text("load", "start_container")
    start_k = pf.get("load", "start_slot", "-")
    travel = _arm_travel(pf)
    idx = _container_index(start_c)
    if idx is None or not 1 <= idx <= len(conts):
        raise pf.error("load", "start_container", f"want c1..c{len(conts)} or 1..{len(conts)}, "
                       f"got {start_c!r}")
    if not 1 <= start_k <= conts[idx - 1].slot_count or start_k != int(start_k):
        raise pf.error("load", "start_slot", f"want 1..{conts[idx - 1].slot_count}")
    return Cell(Path(path), tuple(conts), pf.get("load", "size", "m"), idx, int(start_k), *travel,
                pf.get("platform", "x_min", "m"), pf.get("platform", "x_max", "m"),
                pf.get("platform", "y_min", "m"), pf.get("platform", "y_max", "m"), robot_path)


def _container(pf: params.ParamFile, sec: str, name: str) -> Container:
    def g(key: str, unit: str = "m") -> float:
        return pf.get(sec, key, unit)

    n = g("slot_count", "-")
    if n < 1 or n != int(n):
        raise pf.error(sec, "slot_count", f"want a whole number >= 1, got {n:g}")
    return Container(
        name, g("x"), g("y"), math.radians(g("yaw", "deg")) if _unit(pf, sec, "yaw") == "deg"
        else g("yaw", "rad"), g("size_x"), g("size_y"), g("size_z"), g("wall"),
        g("floor_z"), int(n), g("slot_s"), g("slot_d"), g("park_x"), g("park_y"))


def _unit(pf: params.ParamFile, sec: str, key: str) -> str | None:
    e = pf.find(sec, key)
    return e.unit if e else None


def _container_index(text: str) -> int | None:
    t = text.strip().lower()
    if t.startswith("c"):
        t = t[1:]
    if t.startswith("ontainer"):
        t = t[len("ontainer"):]
    return int(t) if t.isdigit() else None


#: the arm joints' sections, J1..J6
ARM_SECTIONS = tuple(f"joint{i}" for i in range(1, 7))


def _arm_travel(pf: params.ParamFile) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The arm joints' ``q_min`` and ``q_max`` (rad; rad or deg in the file, as the
    firmware's reader takes them)."""
    def angle(sec: str, key: str) -> float:
        if _unit(pf, sec, key) == "deg":
            return math.radians(pf.get(sec, key, "deg"))
        return pf.get(sec, key, "rad")

    return (tuple(angle(s, "q_min") for s in ARM_SECTIONS),
            tuple(angle(s, "q_max") for s in ARM_SECTIONS))
