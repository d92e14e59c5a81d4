"""The helicopter's host side without processes (issue 16 items 3, 4, 5, 18):
the envelope read from the firmware, targets below the terrain, a mission's
default limit, when the job is done, settled, how an unfinished mission is
classified, and the pictures' helpers."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hil_bridge import scenario
from hil_bridge.errors import ConfigError
from hil_bridge.vehicles.heli import fcl, plots, terrain
from hil_bridge.vehicles.heli import mission as heli

REPO = Path(__file__).resolve().parents[3]


# ----------------------------------------------------------------------------- envelope, ground


def test_envelope_is_the_firmwares():
    """One definition: fc_params_default's env.* values, z_min_m = 0 (the take-off ground)."""
    text = fcl.FIRMWARE_DEFAULTS_C.read_text()
    assert "p->env.z_min_m = FX_Q16(0.0);" in text
    assert fcl.ENVELOPE["z_min_m"] == 0.0
    assert set(fcl.ENVELOPE) == set(fcl.ENVELOPE_KEYS)
    assert fcl.ENVELOPE["v_max_mps"] == 15.0 and fcl.ENVELOPE["p_min_m"] == 0.2


def test_firmware_defaults_missing_field_is_one_error(tmp_path):
    f = tmp_path / "fc_ctrl.c"
    f.write_text("void fc_params_default(fc_params_t *p) {\n"
                 "    p->env.xy_max_m = FX_Q16(5.0);\n}\n")
    with pytest.raises(ConfigError, match=r"sets no env\.z_min_m"):
        fcl.firmware_defaults(f)


def test_point_below_the_take_off_ground_is_refused():
    with pytest.raises(ConfigError,
                       match=r":1: 'FLY-TO-POINT\(0,0,-5,2,1\)': z outside the flight envelope "
                             r"\(z 0\.\.1000;"):
        fcl.parse_fcl("FLY-TO-POINT(0,0,-5,2,1)\nLAND()\n", "below.fcl")
    assert fcl.parse_fcl("FLY-TO-POINT(0,0,0,2,1)")[0].z == 0.0


def test_terrain_heights_follow_the_plant_params():
    flat = terrain.from_plant({})
    assert flat.kind == "flat" and float(flat.height(25, 0)) == 0.0
    slope = terrain.from_plant({"terrain": "slope"})
    assert float(slope.height(10, 3)) == 0.0
    assert float(slope.height(25, 0)) == pytest.approx(10 * math.tan(math.radians(12)))
    steeper = terrain.from_plant({"terrain": "slope", "slope_deg": 20, "slope_x0": 5})
    assert float(steeper.height(25, 0)) == pytest.approx(20 * math.tan(math.radians(20)))
    table = terrain.from_plant({"terrain": "table"})
    assert float(table.height(35, 0)) == 1.0 and float(table.height(35, 6)) == 0.0
    with pytest.raises(ConfigError, match="terrain=hills"):
        terrain.from_plant({"terrain": "hills"})


def test_point_below_the_terrain_is_refused():
    cmds = fcl.parse_fcl("FLY-TO-POINT(0,0,8,2,1)\nFLY-TO-POINT(25,0,1,4,1.5)\nLAND()\n")
    fcl.check_terrain(cmds, terrain.from_plant({}), "m.fcl")  # flat: 1 m is above it
    with pytest.raises(ConfigError, match=r"m\.fcl:2: .*z 1 m is below the ground \(2\.13 m "
                                          r"at x 25, y 0 on the slope terrain"):
        fcl.check_terrain(cmds, terrain.from_plant({"terrain": "slope"}), "m.fcl")
    on_table = fcl.parse_fcl("FLY-TO-POINT(35,0,0.5,2,1)")
    with pytest.raises(ConfigError, match="below the ground"):
        fcl.check_terrain(on_table, terrain.from_plant({"terrain": "table"}), "t.fcl")


# ----------------------------------------------------------------------------- the run's limit


def test_default_limit_from_legs_and_speeds():
    """square.fcl: 10 m up at 2 m/s, four 40 m legs at 4 m/s, LAND from 10 m (1.5 m/s down to
    3 m, then 0.3 m/s): 1.25 x 59.67 s + 20 s, rounded up."""
    cmds = fcl.load_mission(REPO / "examples" / "square.fcl")
    legs = 10 / 2 + 4 * 40 / 4
    land = (10 - 3) / 1.5 + 3 / 0.3
    assert heli.mission_limit_s(cmds) == math.ceil(1.25 * (legs + land) + 20) == 95
    # on a slope the descent ends on the ground below the last point
    slope = fcl.load_mission(REPO / "examples" / "slope_landing.fcl")
    assert (heli.mission_limit_s(slope, terrain.from_plant({"terrain": "slope"}))
            < heli.mission_limit_s(slope))


def test_scenario_without_duration_takes_the_missions_limit():
    s = scenario.load("heli-mission")
    assert "duration_s" not in s.raw
    assert s.duration_s == heli.mission_limit_s(fcl.load_mission(REPO / "examples" / "square.fcl"))
    assert scenario.load("heli-mission", ["duration_s=30"]).duration_s == 30.0


def test_scenario_of_a_kind_without_a_default_still_needs_duration(tmp_path):
    f = tmp_path / "x.toml"
    f.write_text('kind = "basic"\n[plant]\nmodel = "helicopter"\n')
    with pytest.raises(ConfigError, match="'duration_s': missing"):
        scenario.load(str(f))


# ----------------------------------------------------------------------------- end of run


@pytest.mark.parametrize("cmds,done,mode,want", [
    (["FLY-TO-POINT(0, 0, 4, 2, 1)", "LAND()"], 2, "landed", True),
    (["FLY-TO-POINT(0, 0, 4, 2, 1)", "LAND()"], 1, "landed", False),   # landed before the end
    (["FLY-TO-POINT(0, 0, 4, 2, 1)", "LAND()"], 2, "land", False),
    (["FLY-TO-POINT(0, 0, 4, 2, 1)"], 1, "hover", True),               # no LAND: hovering there
    (["FLY-TO-POINT(0, 0, 4, 2, 1)"], 1, "link_hover", False),
    ([], 0, "landed", False),
])
def test_job_done(cmds, done, mode, want):
    assert heli.job_done(cmds, done, mode) is want


@pytest.mark.parametrize("end,host,want", [
    ("host_done", {}, "job_done"),
    ("duration_limit", {}, "limit"),
    ("signal", {"job_done_t_s": 12.0}, "job_done"),
    ("signal", {"job_done_t_s": None}, "signal"),
    ("dead", {}, "dead"),
])
def test_ended_by(end, host, want):
    assert heli.ended_by(end, host) == want


def _traj(t, x, y, z=None, vz=None, contacts=None):
    n = len(t)
    z = np.full(n, 10.0) if z is None else np.asarray(z, float)
    zeros = np.zeros(n)
    return {"t_s": np.asarray(t, float), "x_m": np.asarray(x, float),
            "y_m": np.asarray(y, float), "z_m": z, "roll_rad": zeros, "pitch_rad": zeros,
            "yaw_rad": zeros, "vz_mps": zeros if vz is None else np.asarray(vz, float),
            "gear_contacts": zeros if contacts is None else np.asarray(contacts, float),
            "hull_contact": zeros, "ground_m": zeros}


def test_settled_needs_contact_and_still_for_the_window():
    t = np.arange(0, 5.0, 0.01)
    still = _traj(t, t * 0, t * 0, vz=t * 0, contacts=np.full(len(t), 4))
    assert heli.settled(still)
    bouncing = _traj(t, t * 0, t * 0, vz=np.where(t > 4.5, 0.2, 0.0),
                     contacts=np.full(len(t), 4))
    assert not heli.settled(bouncing)
    lifted = _traj(t, t * 0, t * 0, vz=t * 0, contacts=np.where(t > 4.8, 0, 4))
    assert not heli.settled(lifted)


# ----------------------------------------------------------------------------- outcome classes

_OUT_AND_BACK = fcl.parse_fcl("FLY-TO-POINT(0,0,10,2,1)\nFLY-TO-POINT(200,0,10,8,3)\n"
                              "FLY-TO-POINT(0,0,10,8,3)\nFLY-TO-POINT(200,10,10,8,3)\nLAND()\n")
#: the firmware's done events: point 1 at 5 s, 2 at 30 s, 3 at 55 s
_DONES = {"events": [{"event": "done", "t_s": ts, "t_fw_s": ts, "seq": i}
                     for i, ts in enumerate((5.0, 30.0, 55.0), 1)]}


def _out_and_back(last_leg_vx: float) -> dict[str, np.ndarray]:
    """Out to x = 200 (10 m from point 4) and back, then 10 s on the leg to point 4."""
    t = np.linspace(0.0, 65.0, 651)
    x = np.interp(t, [0, 5, 30, 55, 65], [0, 0, 200, 0, 10 * last_leg_vx])
    return _traj(t, x, np.zeros(len(t)))


def _classify(tr, ended="limit", limit=65.0):
    res = {"hull_contact": False, "max_tilt_in_flight_deg": 0.0, "landed": False,
           "landing_tilt_deg": 0.0, "points_reached": 3, "points_total": 4, "ended_by": ended}
    return heli.classify(res, tr, _OUT_AND_BACK, 30.0, True, _DONES, limit)


def test_unfinished_mission_still_on_its_way_is_too_slow():
    """Issue 16 item 3: the closest approach to point 4 counts since its leg began (55 s),
    not over the whole flight (10 m at 30 s, on the way to point 2)."""
    outcome, why = _classify(_out_and_back(+8.0))
    assert outcome == "too_slow", why
    assert why == "the run's 65 s limit ended it on the way to point 4 (120 m to go)"


def test_flying_away_from_the_legs_point_is_lost_horizontal_control():
    outcome, why = _classify(_out_and_back(-8.0))
    assert outcome == "lost_horizontal_control"
    assert why == "280 m from point 4, was 200 m on this leg"


def test_unfinished_after_an_emergency_mode_names_it():
    """A run whose controller went to sensor_hover (navigation lost) and did not
    finish says so, not only that the limit cut it."""
    host = {"events": [*_DONES["events"],
                       {"event": "mode_change", "mode": "sensor_hover", "t_s": 49.0}]}
    res = {"hull_contact": False, "max_tilt_in_flight_deg": 0.0, "landed": False,
           "landing_tilt_deg": 0.0, "points_reached": 3, "points_total": 4, "ended_by": "limit"}
    outcome, why = heli.classify(res, _out_and_back(+8.0), _OUT_AND_BACK, 30.0, True, host, 65.0)
    assert outcome == "too_slow"
    assert why.endswith("(120 m to go); the controller went to sensor_hover at 49.0 s"), why


def test_unfinished_without_the_limit_says_the_run_ended():
    assert _classify(_out_and_back(+8.0), ended="signal")[1].startswith("the run ended on the way")


# ----------------------------------------------------------------------------- pictures


def test_points_at_one_place_share_one_label():
    line = heli.mission_path(fcl.load_mission(REPO / "examples" / "square.fcl"), (0, 0, 0.6))
    labels = [text for _, text in plots._point_labels(line[1:])]
    assert labels == ["1, 5", "2", "3", "4"]


def test_yaw_breaks_at_the_wrap_instead_of_a_360_degree_line():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    yaw = np.array([170.0, 179.0, -179.0, -170.0])
    tt, yy = plots.break_wraps(t, yaw)
    assert np.isnan(yy[2]) and np.isnan(tt[2]) and len(yy) == 5
    finite = yy[~np.isnan(yy)]
    assert np.abs(np.diff(finite[:2])).max() < 180 and np.abs(np.diff(finite[2:])).max() < 180


def test_mode_spans_from_the_mode_changes():
    ev = [{"event": "mode_change", "mode": "takeoff", "t_s": 0.1, "t_fw_s": 0.03},
          {"event": "done", "t_s": 5.0, "t_fw_s": 5.0},
          {"event": "mode_change", "mode": "fly", "t_s": 2.0, "t_fw_s": 1.7},
          {"event": "mode_change", "mode": "landed", "t_s": 9.0, "t_fw_s": 8.9}]
    assert plots.mode_spans(ev, 10.0) == [(0.0, 0.03, "idle"), (0.03, 1.7, "takeoff"),
                                          (1.7, 8.9, "fly"), (8.9, 10.0, "landed")]


# ----------------------------------------------------------------------------- the mission link


def test_command_whose_first_frame_got_no_flow_control_is_sent_again(tmp_path):
    """A real-time run's first FLY-TO-POINT went out before the firmware was up: no flow
    control, the sender gave it up after N_Bs (1 s) and the mission went on without it
    (the firmware flew LAND as command 1). Now the host sends it again."""
    import can

    from hil_bridge.lockstep import Host
    from hil_bridge.vehicles.heli.mission import ISOTP_REQ_ID, ISOTP_RSP_ID

    sent: list[can.Message] = []
    host = Host(sent.append, {"commands": ["FLY-TO-POINT(0, 0, 4, 2, 0.8)", "LAND()"]},
                tmp_path, period_ticks=10)
    gen = heli.script_mission(host)
    first_frames = []
    tick = 0
    while tick < 2500:
        host.tick = tick
        n = len(sent)
        tick += next(gen)
        first_frames += [m for m in sent[n:] if m.arbitration_id == ISOTP_REQ_ID
                         and m.data[0] >> 4 == 1]
        if len(first_frames) == 2:
            break
    assert len(first_frames) == 2 and first_frames[0].data == first_frames[1].data
    assert 1.0 < host.t_s < 1.6 and host.result["commands_resent"] == 1
    # the second time the firmware answers: the rest of the message follows, not LAND
    fc = can.Message(arbitration_id=ISOTP_RSP_ID, is_extended_id=False, data=bytes([0x30, 0, 0]))
    for h in host.handlers:
        h(fc)
    n = len(sent)
    host.tick = tick
    next(gen)
    cfs = [m for m in sent[n:] if m.arbitration_id == ISOTP_REQ_ID]
    assert cfs and all(m.data[0] >> 4 == 2 for m in cfs)


def test_flight_ctrl_gets_the_scenario_period() -> None:
    """A scenario's ``period_ticks`` reaches ``flight_ctrl`` (the plant checks its
    HELLO against it), unless the node's options name one themselves."""
    from hil_bridge.vehicles.heli.kind import flight_argv

    n = scenario.Node(name="fc", program="flight_ctrl", node_id=16, period_ticks=20)
    assert flight_argv(n) == ["--period-ticks", "20"]
    n = scenario.Node(name="fc", program="flight_ctrl", node_id=16, period_ticks=20,
                      options={"period_ticks": 30, "link_timeout_s": 2})
    assert flight_argv(n) == ["--period-ticks", "30", "--link-timeout-s", "2"]
