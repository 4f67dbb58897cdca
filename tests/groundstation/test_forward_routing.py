"""Two-way --forward (groundstation/forward.py) around a real ground-station session on a virtual clock:
what a forward client sends reaches the vehicle or the ground station as fits, never the actuators."""
import pytest

from groundstation.forward import CONTROL_COMMANDS, Forwarder, client_route
from groundstation.mission import find_mission, load_mission
from groundstation.pilot import pilot_for_autopilot
from groundstation.runs.session import build_session
from links.clock import VirtualClock
from links.endpoint import MavEndpoint
from links.transport import memory_pair


class Rig:
    def __init__(self, mission_name="zero_velocity", on_raw=lambda *a: None):
        self.clock = VirtualClock()
        gs_t, veh_t = memory_pair("gs", "vehicle")
        self.gs = MavEndpoint(gs_t, self.clock, src_system=255, src_component=190).start()
        self.veh = MavEndpoint(veh_t, self.clock, src_system=1, src_component=1).start()
        out_t, cli_t = memory_pair("fwd", "client")
        self.out = MavEndpoint(out_t, self.clock, src_system=255, src_component=190).start()
        self.cli = MavEndpoint(cli_t, self.clock, src_system=245, src_component=190).start()
        mission = load_mission(find_mission(mission_name))
        self.session = build_session(mission, self.clock, self.gs, delay_compensation=False, probe_hz=None,
                                     on_raw=on_raw)
        self.ap = self.session.autopilot
        self.pilot = pilot_for_autopilot(self.clock, self.ap)
        self.fwd = Forwarder(self.clock, self.gs, [self.out], autopilot=self.ap, vehicle_sysid=1, pilot=self.pilot)
        self.at_vehicle, self.at_client = [], []
        self.veh.on_message(lambda m, t: self.at_vehicle.append(m))
        self.cli.on_message(lambda m, t: self.at_client.append(m))

    def run(self, dt=0.05):
        self.clock.run_until(self.clock.now() + dt)

    def vehicle_types(self):
        return [m.get_type() for m in self.at_vehicle if m.get_type() != "HOVER_ACTUATOR_CMD"]


@pytest.fixture
def rig():
    return Rig()


def test_params_and_requests_reach_the_vehicle_under_the_client_ids(rig):
    c = rig.cli.mav
    rig.cli.send(c.param_request_list_encode(1, 1))
    rig.cli.send(c.param_set_encode(1, 1, b"FS_TIMEOUT", 0.4, 9))
    rig.cli.send(c.command_long_encode(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0))   # REQUEST_MESSAGE AUTOPILOT_VERSION
    rig.cli.send(c.file_transfer_protocol_encode(0, 1, 1, bytearray(251)))
    rig.run()
    got = [m for m in rig.at_vehicle if m.get_type() != "HOVER_ACTUATOR_CMD"]
    assert [m.get_type() for m in got] == ["PARAM_REQUEST_LIST", "PARAM_SET", "COMMAND_LONG",
                                           "FILE_TRANSFER_PROTOCOL"]
    assert {(m.get_srcSystem(), m.get_srcComponent()) for m in got} == {(245, 190)}
    assert got[1].param_value == pytest.approx(0.4) and got[2].param1 == 148
    # the vehicle's answer comes back down the stream
    rig.veh.send(rig.veh.mav.param_value_encode(b"FS_TIMEOUT", 0.4, 9, 1, 0))
    rig.run()
    assert "PARAM_VALUE" in [m.get_type() for m in rig.at_client]


def test_arming_and_mode_denied_while_flying_relayed_when_not(rig):
    c = rig.cli.mav
    rig.cli.send(c.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    rig.run()
    assert "COMMAND_LONG" in rig.vehicle_types()           # not flying yet: the vehicle decides
    rig.at_vehicle.clear()
    rig.ap.start()
    for cmd in (400, 176, 183, 16, 20):                       # arm, mode, servo, waypoint, RTL
        rig.cli.send(c.command_long_encode(1, 1, cmd, 0, 1, 0, 0, 0, 0, 0, 0))
    rig.cli.send(c.command_int_encode(1, 1, 0, 192, 0, 0, 0, 0, 0, 0, 0, 0, 0))   # DO_REPOSITION
    rig.cli.send(c.set_mode_encode(1, 1, 0))
    rig.run()
    assert rig.vehicle_types() == []
    acks = [m for m in rig.at_client if m.get_type() == "COMMAND_ACK"]
    assert [a.command for a in acks] == [400, 176, 183, 16, 20, 192, 11]
    for a in acks:
        assert a.result == 2 and (a.get_srcSystem(), a.get_srcComponent()) == (1, 1)   # DENIED, from the vehicle
        assert (a.target_system, a.target_component) == (245, 190)
    assert rig.fwd.denied == 7


def test_actuator_commands_never_pass(rig):
    rig.ap.start()
    c = rig.cli.mav
    rig.cli.send(c.hover_actuator_cmd_encode(0, 1, 1, 9, 1900.0, 9000.0, 1))
    rig.run()
    cmds = [m for m in rig.at_vehicle if m.get_type() == "HOVER_ACTUATOR_CMD"]
    assert cmds and all(m.get_srcSystem() == 255 and m.get_srcComponent() == 190 for m in cmds)
    assert all(m.seq != 9 or m.rudder_pulse_us != 1900.0 for m in cmds)
    assert rig.fwd.refused_actuator == 1


def test_mission_protocol_answered_unsupported(rig):
    c = rig.cli.mav
    rig.cli.send(c.mission_request_list_encode(1, 1, 0))
    rig.cli.send(c.mission_count_encode(1, 1, 3, 0))
    rig.cli.send(c.mission_clear_all_encode(1, 1, 1))
    rig.run()
    acks = [m for m in rig.at_client if m.get_type() == "MISSION_ACK"]
    assert [(a.type, a.mission_type) for a in acks] == [(3, 0), (3, 0), (3, 1)]   # MAV_MISSION_UNSUPPORTED
    assert all((a.target_system, a.target_component) == (245, 190) for a in acks)
    assert rig.vehicle_types() == []


def test_manual_control_from_a_client_drives_the_manual_law():
    rig = Rig("waypoints")   # any mission: a manual phase is swapped in by the console-style override
    rig.ap.start()
    rig.ap.executive.override("manual", {})
    rig.run(0.05)
    rig.cli.send(rig.cli.mav.manual_control_encode(1, 800, 0, 500, 0, 0))
    rig.run(0.05)
    law = rig.ap.executive.current_law
    assert law.axes[0] == 800.0
    assert law.references(rig.clock.now() - rig.ap.t0)[0] > 0
    assert "MANUAL_CONTROL" not in rig.vehicle_types()
    rig.run(1.0)                                         # input stopped: released after the law's timeout
    assert law.references(rig.clock.now() - rig.ap.t0) == (0.0, 0.0)


def test_home_position_is_the_room_origin(rig):
    from groundstation.telemetry.room_origin import RoomOrigin

    rig.ap.room_origin = RoomOrigin(38.99, -76.94, 20.0, 30.0)
    c = rig.cli.mav
    rig.cli.send(c.command_long_encode(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0))   # REQUEST_MESSAGE HOME_POSITION
    rig.cli.send(c.command_long_encode(1, 1, 410, 0, 0, 0, 0, 0, 0, 0, 0))     # GET_HOME_POSITION
    rig.run()
    acks = [m for m in rig.at_client if m.get_type() == "COMMAND_ACK"]
    homes = [m for m in rig.at_client if m.get_type() == "HOME_POSITION"]
    assert [(a.command, a.result) for a in acks] == [(512, 0), (410, 0)]
    assert len(homes) == 2 and (homes[0].latitude, homes[0].longitude, homes[0].altitude) == (389900000, -769400000,
                                                                                               20000)
    assert "COMMAND_LONG" not in rig.vehicle_types()


def test_routes_table():
    assert client_route("COMMAND_LONG", 400) == "deny" and client_route("COMMAND_INT", 511) == "vehicle"
    assert client_route("HEARTBEAT") == "drop" and client_route("TIMESYNC") == "drop"
    assert client_route("RC_CHANNELS_OVERRIDE") == "pilot"
    assert client_route("COMMAND_LONG", 512, 242) == "home" and client_route("COMMAND_LONG", 512, 148) == "vehicle"
    assert 511 not in CONTROL_COMMANDS and 512 not in CONTROL_COMMANDS and 520 not in CONTROL_COMMANDS


def test_tlog_and_forward_carry_the_same_global_position():
    """The tlog's GLOBAL_POSITION_INT (the autopilot's step) and the forward's (10 Hz) come from the one encoder:
    both decode to the flat-earth position of the estimate they carry (mission [room.origin] defaults: 0, 0)."""
    from groundstation.telemetry.room_origin import RoomOrigin, room_to_geodetic
    from links.mavlink_dialect import dialect

    logged = []
    rig = Rig(on_raw=lambda t, buf, link=0: logged.append(bytes(buf)))
    rig.ap.room_origin = RoomOrigin(38.99, -76.94, 20.0, 30.0)
    rig.ap.start()
    rig.run(0.5)
    parser = dialect().MAVLink(None)
    msgs = [parser.decode(bytearray(b)) for b in logged]
    kinds = [m.get_type() for m in msgs]
    assert kinds.count("GLOBAL_POSITION_INT") == kinds.count("ATTITUDE") > 10
    fwd = [m for m in rig.at_client if m.get_type() == "GLOBAL_POSITION_INT"]
    assert 3 <= len(fwd) <= 6 and all(m.get_srcComponent() == 191 for m in fwd)
    for seq in (msgs, rig.at_client):
        lpn = [m for m in seq if m.get_type() == "LOCAL_POSITION_NED"]
        gpi = [m for m in seq if m.get_type() == "GLOBAL_POSITION_INT"]
        for p, g in zip(lpn, gpi):
            lat, lon = room_to_geodetic(p.x, p.y, rig.ap.room_origin)
            assert (g.lat, g.lon) == (round(lat * 1e7), round(lon * 1e7))
            assert g.alt == 20000
