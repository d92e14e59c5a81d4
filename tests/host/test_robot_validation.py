"""Validate the ODE service robot (plant/ode_models/service_robot.c) against Pinocchio.

Both models are built from the SAME file, plant/params/service_robot.params:
ODE through ``build/bin/robot_probe`` (the plant's own loader path), Pinocchio
here through :mod:`hil_bridge.params`, as tests/host/test_arm_validation.py does
for the youBot. Then the plant's own parts Pinocchio has no twin for: the load
resting in a slot, carried by the magnet, dropped; the sense frames; the eight
joints in closed loop with the joint firmware (``build/bin/robot_loop``).
Tolerances are stated and justified next to each test (docs/plant.md,
"Service robot: validation").
"""

from __future__ import annotations

import json
import math
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from hil_bridge.params import ParamFile, load

pin = pytest.importorskip("pinocchio")

REPO = Path(__file__).resolve().parents[2]
PARAMS = REPO / "plant" / "params" / "service_robot.params"
N_STATES = 12
# random torque scale per driven joint (J1..J6 N*m, J7, J8 N): about the
# gravity and inertia torques of a PUMA move (reference table: 46 N*m at J2)
EFFORT = np.array([20.0, 40.0, 15.0, 2.0, 2.0, 1.0, 50.0, 50.0])


# ---------------------------------------------------------------- Pinocchio model


def _dh(d: float, a: float, alpha: float) -> pin.SE3:
    """Tz(d) Tx(a) Rx(alpha): the fixed part of a standard DH link."""
    return pin.SE3(pin.rpy.rotate("x", alpha), np.array([a, 0.0, d]))


def _rz(theta: float) -> pin.SE3:
    return pin.SE3(pin.rpy.rotate("z", theta), np.zeros(3))


def _box(m: float, lx: float, ly: float, lz: float) -> pin.Inertia:
    """ODE's dMassSetBoxTotal (the carriages only translate: it never acts)."""
    i = np.diag([ly**2 + lz**2, lx**2 + lz**2, lx**2 + ly**2]) * m / 12
    return pin.Inertia(m, np.zeros(3), i)


def build_pinocchio(path: Path = PARAMS) -> pin.Model:
    """Platform x, y (prismatic) and the six DH joints as Pinocchio joints.

    Joint i turns about z of DH frame i-1 by q_i + theta_offset_i; the child
    of joint i is moving_i, and DH frame i = moving_i * Tz(d) Tx(a) Rx(alpha)
    (where link i's inertia is given). Reflected rotor inertia is armature:
    G^2 Jm for the arm, Jm (2 pi ticks_per_m / encoder_ticks)^2 for the axes.
    Configuration order here: px, py, q1..q6."""
    pf = load(path)
    model = pin.Model()
    model.gravity.linear = np.array([0.0, 0.0, -pf.get("solver", "gravity", "m/s^2")])
    jx = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "px")
    model.appendBodyToJoint(jx, _box(pf.get("platform", "rail_mass", "kg"), 0.4, 0.4, 0.1),
                            pin.SE3.Identity())
    jy = model.addJoint(jx, pin.JointModelPY(), pin.SE3.Identity(), "py")
    model.appendBodyToJoint(jy, _box(pf.get("platform", "mass", "kg"), 0.5, 0.5, 0.2),
                            pin.SE3.Identity())
    k_rad_m = 2 * math.pi * pf.get("platform", "ticks_per_m", "tick/m") / pf.get(
        "platform", "encoder_ticks", "tick/rev"
    )
    a_lin = pf.get("platform", "rotor_inertia", "kg*m^2") * k_rad_m**2
    armature = [a_lin, a_lin]
    lo = [pf.get("platform", "x_min", "m"), pf.get("platform", "y_min", "m")]
    hi = [pf.get("platform", "x_max", "m"), pf.get("platform", "y_max", "m")]
    parent = jy
    placement = pin.SE3(np.eye(3), np.array([0, 0, pf.get("platform", "base_z", "m")]))
    for i in range(1, 7):
        s = f"joint{i}"
        dh = _dh(pf.get(s, "d", "m"), pf.get(s, "a", "m"), pf.get(s, "alpha", "rad"))
        jid = model.addJoint(
            parent, pin.JointModelRZ(), placement * _rz(pf.get(s, "theta_offset", "rad")), s
        )
        c = np.array([pf.get(s, k, "m") for k in ("com_x", "com_y", "com_z")])
        inertia = np.diag([pf.get(s, k, "kg*m^2") for k in ("ixx", "iyy", "izz")])
        model.appendBodyToJoint(jid, dh.act(pin.Inertia(pf.get(s, "mass", "kg"), c, inertia)),
                                pin.SE3.Identity())
        armature.append(pf.get(s, "gear_ratio", "-") ** 2 * pf.get(s, "rotor_inertia", "kg*m^2"))
        lo.append(pf.get(s, "q_min", "rad"))
        hi.append(pf.get(s, "q_max", "rad"))
        parent, placement = jid, dh
    model.armature = np.array(armature)
    model.lowerPositionLimit = np.array(lo)
    model.upperPositionLimit = np.array(hi)
    tool = placement * pin.SE3(np.eye(3), np.array([0, 0, pf.get("grip", "tool_d", "m")]))
    model.addFrame(pin.Frame("grip", parent, 0, tool, pin.FrameType.OP_FRAME))
    return model


# ---------------------------------------------------------------- helpers


def _v(x: np.ndarray) -> str:
    return ",".join(repr(float(y)) for y in x)


def _to_pin(x8: np.ndarray) -> np.ndarray:
    """Probe order (q1..q6, px, py) -> Pinocchio order (px, py, q1..q6)."""
    return np.concatenate([x8[6:], x8[:6]])


def _from_pin(x: np.ndarray) -> np.ndarray:
    return np.concatenate([x[2:], x[:2]])


@pytest.fixture(scope="module")
def probe(bin_path: Callable[[str], Path]) -> Callable[..., dict]:
    exe = bin_path("robot_probe")

    def run(*args: str, opts: tuple[str, ...] = ("friction=off",)) -> dict:
        cmd = [str(exe), "--params", str(PARAMS)]
        for o in opts:
            cmd += ["--opt", o]
        out = subprocess.run(
            [*cmd, *args], capture_output=True, text=True, timeout=120, check=True
        ).stdout
        return json.loads(out)

    return run


@pytest.fixture(scope="module")
def model() -> pin.Model:
    return build_pinocchio()


@pytest.fixture(scope="module")
def pf() -> ParamFile:
    return load(PARAMS)


def _random_states(model: pin.Model, seed: int, margin: float = 0.1):
    """(x8, v8, f8) in probe order: poses inside the ranges (J6, unlimited in
    the plant, within its published +-266 deg), rates up to 1 rad/s, 0.5 m/s."""
    rng = np.random.default_rng(seed)
    lo = model.lowerPositionLimit + margin
    hi = model.upperPositionLimit - margin
    for _ in range(N_STATES):
        x = _from_pin(rng.uniform(lo, hi))
        v = np.concatenate([rng.uniform(-1, 1, 6), rng.uniform(-0.5, 0.5, 2)])
        f = rng.uniform(-1, 1, 8) * EFFORT
        yield x, v, f


def _args(x: np.ndarray, v: np.ndarray | None = None) -> list[str]:
    out = ["--q", _v(x[:6]), "--p", _v(x[6:])]
    if v is not None:
        out += ["--qd", _v(v[:6]), "--pd", _v(v[6:])]
    return out


# ---------------------------------------------------------------- kinematics


def test_grip_pose_matches(probe, model) -> None:
    """Forward kinematics on the platform: the same DH reading on both sides.
    Tolerance 1e-12: both are products of the same matrices."""
    data = model.createData()
    fid = model.getFrameId("grip")
    for x, _, _ in _random_states(model, seed=11):
        got = probe("fk", *_args(x))
        pin.framesForwardKinematics(model, data, _to_pin(x))
        ref = data.oMf[fid]
        assert np.allclose(got["p_m"], ref.translation, atol=1e-12, rtol=0)
        w, qx, qy, qz = got["quat_wxyz"]
        rot = pin.Quaternion(w, qx, qy, qz).toRotationMatrix()
        assert np.allclose(rot, ref.rotation, atol=1e-9, rtol=0)


def test_home_pose_grip_1m_above_floor_pointing_down(probe, pf) -> None:
    """[WITAS-paper] §3.3: at home the grip is about 1 m above the ground; here
    it also points straight down (so it carries the load upright)."""
    home = [pf.get(f"joint{i}", "q_home", "rad") for i in range(1, 7)]
    got = probe("fk", "--q", _v(np.array(home)), "--p", "0,0")
    assert abs(got["p_m"][2] - 1.0) < 0.01
    w, qx, qy, qz = got["quat_wxyz"]
    z_axis = pin.Quaternion(w, qx, qy, qz).toRotationMatrix()[:, 2]
    assert np.allclose(z_axis, [0, 0, -1], atol=1e-9)


def test_slots_follow_the_contract_formula(probe, pf) -> None:
    """Slot k of container c: ref + Rz(yaw) (slot_d + (k-1) slot_s, 0, 0) at
    floor_z (docs/plant.md); the load starts on start_container.start_slot,
    its centre size/2 above it."""
    got = probe("check")
    want = []
    for c in (1, 2):
        s = f"container{c}"
        x, y, yaw = pf.get(s, "x", "m"), pf.get(s, "y", "m"), pf.get(s, "yaw", "rad")
        for k in range(1, int(pf.get(s, "slot_count", "-")) + 1):
            u = pf.get(s, "slot_d", "m") + (k - 1) * pf.get(s, "slot_s", "m")
            want.append((c, k, [x + math.cos(yaw) * u, y + math.sin(yaw) * u,
                                pf.get(s, "floor_z", "m")]))
    assert [(r["container"], r["slot"]) for r in got["slots"]] == [(c, k) for c, k, _ in want]
    for r, (_, _, p) in zip(got["slots"], want, strict=True):
        assert np.allclose(r["p"], p, atol=1e-12)
    c0, s0 = int(pf.get("load", "start_container", "-")), int(pf.get("load", "start_slot", "-"))
    start = next(p for c, k, p in want if (c, k) == (c0, s0))
    assert np.allclose(got["load_p"], np.add(start, [0, 0, pf.get("load", "size", "m") / 2]))


# ---------------------------------------------------------------- dynamics


def test_gravity_torques_at_rest(probe, model) -> None:
    """Generalised forces holding the robot at rest = Pinocchio's g(q), 12
    seeded poses on the platform. Tolerance 1e-5 N*m + 1e-5 relative: one ODE
    step of h = 10 ms from rest (robot_probe gravity) is exact up to the
    constraints' CFM / h, which grows as 1/h (the 100 kg on the sliders:
    measured 1.9e-6 relative with CFM 1e-12, 2e-4 with ODE's default 1e-10),
    and the rates read at the end of the step, which grow with h (9e-4 at
    0.1 s); a 1 % change of link 2's or 3's mass moves g by more than 1.4e-3
    of its largest entry on every one of these poses."""
    data = model.createData()
    for x, _, _ in _random_states(model, seed=2):
        got = np.array(probe("gravity", *_args(x))["tau"])
        ref = _from_pin(pin.computeGeneralizedGravity(model, data, _to_pin(x)))
        assert np.allclose(got, ref, atol=1e-5, rtol=1e-5), (x, got, ref)


def test_mass_matrix(probe, model) -> None:
    """M(q) (with armature): ODE's response to a unit generalised force at
    rest, a(e_k) - a(0) = column k of M^-1, against Pinocchio's CRBA. Two
    seeded poses; tolerance 1e-6 of the largest entry (the probe's fit error,
    test_arm_validation.py: measured 2e-7)."""
    data = model.createData()
    zero = np.zeros(8)
    for x, _, _ in list(_random_states(model, seed=3))[:2]:
        a0 = np.array(probe("accel", *_args(x, zero), "--tau", _v(zero))["qdd"])
        cols = []
        for k in range(8):
            e = np.zeros(8)
            e[k] = 1.0
            cols.append(np.array(probe("accel", *_args(x, zero), "--tau", _v(e))["qdd"]) - a0)
        minv = np.array(cols).T
        mass = pin.crba(model, data, _to_pin(x))
        mass = np.triu(mass) + np.triu(mass, 1).T
        perm = [2, 3, 4, 5, 6, 7, 0, 1]
        ref = np.linalg.inv(mass[np.ix_(perm, perm)])
        assert np.max(np.abs(minv - ref)) < 1e-6 * np.max(np.abs(ref)), (x, minv, ref)


def test_accelerations_match(probe, model) -> None:
    """qdd = ABA(q, qd, tau) with armature at 12 seeded moving states (mass
    matrix, Coriolis and gravity together). Tolerance 1e-6 of max(|qdd|, 1):
    the probe's own error (cubic fit, Richardson in h) is ~2e-7 there; a 1 %
    change of a link mass moves qdd by more than 1e-3 of that scale."""
    data = model.createData()
    worst = 0.0
    for x, v, f in _random_states(model, seed=1):
        ref = _from_pin(pin.aba(model, data, _to_pin(x), _to_pin(v), _to_pin(f)))
        got = np.array(probe("accel", *_args(x, v), "--tau", _v(f))["qdd"])
        err = np.max(np.abs(got - ref)) / max(np.max(np.abs(ref)), 1.0)
        worst = max(worst, err)
        assert err < 1e-6, (x, v, f, got, ref)
    print(f"accel: worst relative error {worst:.2e} over {N_STATES} states")


# ---------------------------------------------------------------- sense frames


def test_sense_frames(probe, pf) -> None:
    """JOINT_SENSE: motor ticks = direction * gear * q * ticks/rev / 2 pi for
    the arm, direction * ticks_per_m * x for the axes (rounded); the grip
    frame reports the gap and the magnet's supply, not grabbed (magnet off)."""
    x = np.array([0.3, -0.2, -1.0, 0.4, -0.8, 1.2, 0.25, -0.1])
    got = probe("sense", *_args(x))
    for j, row in enumerate(got["joints"]):
        if j < 6:
            s = f"joint{j + 1}"
            want = (pf.get(s, "direction", "-") * pf.get(s, "gear_ratio", "-") * x[j]
                    * pf.get(s, "encoder_ticks", "tick/rev") / (2 * math.pi))
        else:
            want = pf.get("platform", "direction", "-") * pf.get(
                "platform", "ticks_per_m", "tick/m") * x[j]
        assert row["joint"] == j + 1
        assert abs(row["pos_ticks"] - want) <= 0.5 + 1e-6, (j, row, want)
    grip = got["grip"]
    assert grip == {"frames": 1, "gap_um": grip["gap_um"], "magnet_power": 1, "grabbed": 0}
    assert grip["gap_um"] == 65535  # the load is in its slot, far from the grip


# ---------------------------------------------------------------- load, grip, contacts


def _sim(probe, *args: str, opts: tuple[str, ...] = ()) -> list[dict]:
    return probe("sim", *args, opts=opts)["rows"]


def _tilt_deg(q: list[float]) -> float:
    """Angle between the load's z axis and the world's."""
    w, x, y, z = q
    return math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (x * x + y * y)))))


def test_load_resting_in_slot_stays_put(probe, pf) -> None:
    """The load starts on its slot (floor contact springs, friction); over 3 s
    it sinks by the static deflection m g / (4 k) and no further, and does
    not slide or tilt. Tolerance: 0.05 mm around that sag, 0.01 mm sideways."""
    rows = _sim(probe, "--seconds", "3", "--every", "100")
    p0 = np.array(rows[0]["load_p"])
    sag = pf.get("load", "mass", "kg") * pf.get("solver", "gravity", "m/s^2") / (
        4 * pf.get("load", "contact_k", "N/m"))
    for r in rows[10:]:
        d = np.array(r["load_p"]) - p0
        assert abs(d[2] + sag) < 5e-5, (r["t"], d)
        assert np.hypot(d[0], d[1]) < 1e-5
        assert _tilt_deg(r["load_q"]) < 0.01
        assert r["grabbed"] == 0


def test_grabbed_load_follows_the_grip(probe, pf) -> None:
    """Magnet on with the load at the grip; the arm and platform move (servo,
    2 s) to another pose. The three springs keep every connector within
    rest_gap_max (1 mm) of its partner all the way, and the load's centre
    stays size/2 under the grip point along the grip axis (within 1 mm)."""
    rows = _sim(
        probe, "--seconds", "3", "--every", "20", "--magnet-s", "0,100",
        "--to", "1.0,-0.1,-1.2,0.3,-1.2,0.5,0.5,0.3", "--move-s", "2",
        opts=("load_at=grip",),
    )
    gap_max = pf.get("grip", "rest_gap_max", "m")
    half = pf.get("load", "size", "m") / 2
    moved = np.linalg.norm(np.array(rows[-1]["grip_p"]) - np.array(rows[0]["grip_p"]))
    assert moved > 0.5  # it really went somewhere
    for r in rows[1:]:
        assert r["grabbed"] == 1
        assert r["gap_m"] < gap_max, r
        w, x, y, z = r["grip_q"]
        z_axis = pin.Quaternion(w, x, y, z).toRotationMatrix()[:, 2]
        want = np.array(r["grip_p"]) + z_axis * half
        assert np.linalg.norm(np.array(r["load_p"]) - want) < 1e-3, r


def test_magnet_off_drops_the_load_onto_the_floor(probe, pf) -> None:
    """Magnet on for 0.5 s at home (the load hangs ~0.9 m up), then off: the
    load falls, lands and comes to rest flat on the floor: centre size/2 up
    (within 0.2 mm: the contact sag), tilt < 0.5 deg, no motion over the last
    0.5 s (< 1e-4 m)."""
    rows = _sim(probe, "--seconds", "3", "--every", "50", "--magnet-s", "0,0.5",
                opts=("load_at=grip",))
    half = pf.get("load", "size", "m") / 2
    held = [r for r in rows if r["t"] <= 0.5]
    assert all(r["load_p"][2] > 0.8 for r in held)
    assert rows[-1]["grabbed"] == 0
    end = [r for r in rows if r["t"] >= 2.5]
    assert abs(end[-1]["load_p"][2] - half) < 2e-4, end[-1]
    assert _tilt_deg(end[-1]["load_q"]) < 0.5
    spread = np.ptp(np.array([r["load_p"] for r in end]), axis=0)
    assert np.all(spread < 1e-4), spread


def test_magnet_power_lost_drops_the_load(probe) -> None:
    """The fault "magnet power lost" (actuator_loss on robot_ctrl's node 17,
    channel 0, through the model's step env): the magnet command stays on,
    ROBOT_GRIP_SENSE says magnet_power 0 and grabbed 0 from then on, and the
    load falls to the floor and comes to rest."""
    rows = _sim(probe, "--seconds", "2.5", "--every", "50", "--magnet-s", "0,100",
                "--power-off-s", "0.6", opts=("load_at=grip",))
    before = [r for r in rows if 0 < r["t"] < 0.6]
    after = [r for r in rows if r["t"] > 0.6]
    assert before and all(
        r["sense"]["magnet_power"] == 1 and r["sense"]["grabbed"] == 1
        and r["sense"]["gap_um"] < 1000 for r in before
    )
    assert after and all(
        r["sense"]["magnet_power"] == 0 and r["sense"]["grabbed"] == 0 for r in after
    )
    assert abs(rows[-1]["load_p"][2] - 0.05) < 2e-4 and rows[-1]["sense"]["gap_um"] == 65535
    assert np.all(np.ptp(np.array([r["load_p"] for r in rows[-5:]]), axis=0) < 1e-4)


# ---------------------------------------------------------------- the joints in closed loop


def test_joint_firmware_moves_and_holds_every_axis(bin_path, pf) -> None:
    """The joint_ctrl application (profiles puma.j1..j6, platform.x/y) with
    the board model, against the ODE model (build/bin/robot_loop): one
    position command per joint from home; every joint settles within its
    tolerance (2 mrad, 1 mm) inside 2.5 s, overshoots less than 5 mrad / 3 mm
    and draws at most its i_max (the factory AP 6 limit)."""
    to = "-1.2,0.3,-1.6,1.0,-0.6,-1.0,0.5,0.5"
    out = subprocess.run(
        [str(bin_path("robot_loop")), "--params", str(PARAMS), "--to", to, "--seconds", "4"],
        capture_output=True, text=True, timeout=60, check=True,
    ).stdout
    joints = json.loads(out)["joints"]
    assert len(joints) == 8
    for k, j in enumerate(joints):
        sec = f"joint{k + 1}" if k < 6 else "platform"
        assert 0 < j["settled_s"] < 2.5, j
        assert j["overshoot"] < (5e-3 if k < 6 else 3e-3), j
        assert j["i_peak_A"] <= pf.get(sec, "i_max", "A") + 0.01, j


# ---------------------------------------------------------------- bad input


def test_bad_option_is_one_line_exit_2(bin_path) -> None:
    """A user mistake: one line naming it, exit 2, no partial output."""
    r = subprocess.run(
        [str(bin_path("robot_probe")), "--params", str(PARAMS), "--opt", "q0=1,2", "check"],
        capture_output=True, text=True, timeout=30,
    )
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip().splitlines() == [
        "robot_probe: error: option q0=1,2: expected 6 comma-separated numbers"
    ]


def _container_inner(pf: ParamFile, c: int) -> tuple[float, float, float]:
    """Container c's inner far end (x, world), half width and floor top, for
    the yaw-0 container 1 the tests use (docs/plant.md: the inner box runs
    from slot_d - slot_s/2 along its x axis, centred on y)."""
    s = f"container{c}"
    assert pf.get(s, "yaw", "rad") == 0
    x1 = (pf.get(s, "x", "m") + pf.get(s, "slot_d", "m") - pf.get(s, "slot_s", "m") / 2
          + pf.get(s, "size_x", "m"))
    return x1, pf.get(s, "size_y", "m") / 2, pf.get(s, "floor_z", "m")


@pytest.mark.parametrize(
    "case", ["far_wall", "side_wall", "dropped_in", "off_the_open_front"]
)
def test_container_floor_and_walls(probe, pf, case: str) -> None:
    """The load's vertex springs against a container's floor and walls (top
    and front open). Container 1, slot 3 / 2 / 1 (slots at x = 1.7, 1.83,
    1.96 m): slid at 0.6 m/s into the far wall it stops against it; slid
    sideways at 1.2 m/s it stops at the side wall; dropped from 0.25 m above
    the floor it lands on the container's floor; slid out through the open
    front at 1.5 m/s it falls to the ground. Each ends at rest, flat (tilt
    below 0.1 deg, or a quarter turn off the front: it lands on a side face).
    Tolerance 0.5 mm: the contact springs' deflection (0.12 mm at rest)."""
    x1, half_w, floor = _container_inner(pf, 1)
    a = pf.get("load", "size", "m") / 2
    start, vel = {
        "far_wall": ("1.96,0,0.55", "0.6,0,0"),
        "side_wall": ("1.83,0,0.55", "0,1.2,0"),
        "dropped_in": ("1.83,0,0.8", "0,0,0"),
        "off_the_open_front": ("1.7,0,0.55", "-1.5,0,0"),
    }[case]
    rows = _sim(probe, "--free", "1", "--seconds", "3", "--every", "100",
                opts=(f"load_p={start}", f"load_v={vel}"))
    end = np.array(rows[-1]["load_p"])
    assert np.all(np.ptp(np.array([r["load_p"] for r in rows[-5:]]), axis=0) < 1e-5)  # at rest
    tilt = _tilt_deg(rows[-1]["load_q"])
    if case == "off_the_open_front":
        assert abs(end[2] - a) < 5e-4 and end[0] < x1 - 0.4  # on the ground, in front of it
        assert min(tilt, abs(tilt - 90), abs(tilt - 180)) < 0.1
        return
    assert abs(end[2] - (floor + a)) < 5e-4 and tilt < 0.1  # on the container's floor
    if case == "far_wall":
        assert abs(end[0] - (x1 - a)) < 5e-4
    elif case == "side_wall":
        assert abs(end[1] - (half_w - a)) < 5e-4
    else:
        assert np.allclose(end[:2], [1.83, 0.0], atol=1e-6)


@pytest.mark.parametrize(
    ("section", "old", "new", "message"),
    [
        ("joint3", "q_home = ", None, "joint3.q_home: missing field (want a value in rad)"),
        ("joint2", "q_min = -2.35619449 rad", "q_min = -135 deg",
         "joint2.q_min: wrong unit 'deg' (expected 'rad')"),
        ("joint2", "q_home = -0.2617993878 rad", "q_home = 3 rad",
         "joint2.q_home: outside [q_min, q_max]"),
        ("container1", "slot_count = 3 -", "slot_count = 2 -",
         "container1.slot_count: must be an integer 3..99"),
        ("load", "start_slot = 1 -", "start_slot = 4 -",
         "load.start_slot: no such slot in container 1"),
        ("platform", "x_min = -0.5 m", "x_min = 0.1 m",
         "platform.x_min: the travel must contain the origin (x_min < 0 < x_max, y likewise)"),
    ],
)
def test_bad_parameter_file(bin_path, tmp_path, section, old, new, message) -> None:
    """A broken parameter file: one line naming the file, the field and the
    problem (the line number when the field is there), exit 2."""
    lines = PARAMS.read_text().splitlines()
    sec = None
    for k, line in enumerate(lines):
        if line.startswith("["):
            sec = line.strip("[]")
        if sec == section and line.startswith(old):
            lines[k] = new + "  # test" if new is not None else "# removed"
            break
    else:
        pytest.fail(f"{section}: no line starting {old!r}")
    bad = tmp_path / "bad.params"
    bad.write_text("\n".join(lines) + "\n")
    r = subprocess.run(
        [str(bin_path("robot_probe")), "--params", str(bad), "check"],
        capture_output=True, text=True, timeout=30,
    )
    assert r.returncode == 2 and r.stdout == ""
    [err] = r.stderr.strip().splitlines()
    assert err.startswith(f"robot_probe: error: {bad}") and err.endswith(message), err
