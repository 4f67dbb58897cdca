"""The emulated world on a clock: hovercraft dynamics, its actuator chain, and the sensors' schedules.

Events (all on the clock passed in, scheduled at construction, cancelled by :meth:`EmulatedWorld.close`):

- physics: a committed RK4 step of eq. 2.11 ending on every instant of the grid t0 + k ``physics_dt`` (1 ms);
  the world is also advanced to the present before every actuator change, so a latch or a brake end acts at
  its exact instant.  The grid is not a clock event: the steps up to an instant are committed when the world
  is next read or changed (:meth:`EmulatedWorld.catch_up`), the same steps in the same order as a 1 kHz timer
  would make (the same trace, bit for bit), without a thousand clock events a second (issue 16);
- servo frame every ``servo_period_s`` (50 Hz): the pulse written last is latched;
- ESC frame every ``esc_period_s`` (20 ms): the throttle written last is latched (reversing rule in
  :mod:`.actuators.esc`), the brake end is an event of its own exactly ``esc_brake_s`` later;
- IMU tick every ``[imu].period_s`` (6.5536 ms): the sample is delivered ``read_delay_s`` later;
- Cricket: unit k owns slot k of each cycle of n x ``slot_s``; it chirps ``chirp_delay_s`` into its slot
  (the measurement time) and its report is ready ``report_delay_s`` after its slot ends.

Sensors read the state at their own instants without committing anything (a partial RK4 step from the
last committed one), so who reads, and when, never changes the trajectory: same seed and same commands,
same trace.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .actuators.esc import ReversingEsc
from .actuators.motor import Motor
from .actuators.servo import Servo
from .actuators.thrust import ThrustOfRudder
from ..devices.interfaces import ImuSample
from .dynamics import RigidBody, dissipative_wrench
from .room import Room
from .sensors.cricket import CricketClient
from .sensors.imu import Imu3dmGx1
from .vehicle_truth import VehicleTruth

PHYSICS_DT = 0.001

# SeedSequence.spawn indices, fixed so that adding a component never reshuffles the others.
SEED_IMU, SEED_ROOM, SEED_PHASES, SEED_CRICKET0 = 0, 1, 2, 4
SEED_STOCK_BEACONS = 14     # MIT stock firmware's beacon chirp times
N_SEED_STREAMS = 16


def seed_streams(seed: int) -> list[np.random.Generator]:
    """One generator per component from the mission seed (SeedSequence.spawn)."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence(int(seed)).spawn(N_SEED_STREAMS)]


class EmulatedWorld:
    """Base: actuators, encoder, IMU and Cricket schedules; subclasses provide the motion."""

    def __init__(self, clock, truth: VehicleTruth, room: Room, seed: int, *,
                 imu_mount: tuple[float, float] | None = None,
                 cricket_units: list | None = None, initial_rate: float = 0.0) -> None:
        self.clock = clock
        self.truth = truth
        self.room = room
        self.t = clock.now()
        self.t0 = self.t
        self.timers: list = []
        self.closed = False
        rngs = seed_streams(seed)
        self._rngs = rngs
        # actuator chain
        self.servo = Servo(truth)
        self.esc = ReversingEsc(truth.esc_brake)
        self.motor = Motor(truth)
        self._brake_timer = None
        self.lift_cmd = True
        # sensors
        imu_cfg = truth.imu
        self.imu = Imu3dmGx1(imu_cfg, rngs[SEED_IMU], initial_rate=initial_rate, mount=imu_mount,
                             disturbances=room.mag_disturbances)
        self.imu_period = self.imu.period
        self.imu_read_delay = float(imu_cfg["read_delay_s"])
        self.imu_callback: Callable[[ImuSample], None] | None = None
        self.imu_tick = 0
        units = truth.cricket["units"] if cricket_units is None else cricket_units
        self.cricket_units = [(float(u[0]), float(u[1])) for u in units]
        self.crickets = [CricketClient(k, room, truth.cricket, rngs[SEED_CRICKET0 + k])
                         for k in range(len(self.cricket_units))]
        self.cricket_callbacks: dict[int, Callable | None] = {k: None for k in range(len(self.crickets))}
        self.slot_s = float(truth.cricket["slot_s"])
        self.chirp_delay = float(truth.cricket["chirp_delay_s"])
        self.report_delay = float(truth.cricket["report_delay_s"])
        self.phases = rngs[SEED_PHASES]

    # -- scheduling ------------------------------------------------------------------------------
    def _schedule_common(self) -> None:
        c, t0, tr = self.clock, self.t0, self.truth
        ph = self.phases.random(3)
        # first frame / tick instants (the devices' free-running phases, seeded); k-th at first + k * period
        self.servo_frame0 = t0 + ph[0] * tr.servo_period
        self.esc_frame0 = t0 + ph[1] * tr.esc_period
        self.imu_tick0 = t0 + ph[2] * self.imu_period
        self.timers.append(c.call_every(tr.servo_period, self._on_servo_frame, start=self.servo_frame0))
        self.timers.append(c.call_every(tr.esc_period, self._on_esc_frame, start=self.esc_frame0))
        self.timers.append(c.call_every(self.imu_period, self._on_imu_tick, start=self.imu_tick0))
        n = len(self.crickets)
        if n and self.crickets[0].firmware == "mit-stock":   # MIT's timing: sensors/cricket.py
            from .sensors.cricket import StockBeaconChirps
            self.timers.append(StockBeaconChirps(self, self._rngs[SEED_STOCK_BEACONS]).start())
        elif n:
            cycle = n * self.slot_s
            for k in range(n):
                self.timers.append(c.call_every(cycle, self._on_chirp, k,
                                                start=t0 + k * self.slot_s + self.chirp_delay))

    def close(self) -> None:
        """Cancel every timer of the world (the devices fall silent)."""
        self.closed = True
        for tm in self.timers:
            tm.cancel()
        if self._brake_timer is not None:
            self._brake_timer.cancel()
        self.timers.clear()

    # -- the physics grid ------------------------------------------------------------------------
    def _start_grid(self, dt: float) -> None:
        """Physics steps end on t0 + k dt, k = 1, 2, ... (the k-th instant computed as a drift-free periodic
        timer started at t0 + dt computes it: first + k * period)."""
        self._grid_first = self.t0 + dt
        self._grid_dt = float(dt)
        self._grid_k = 0
        self._grid_next = self._grid_first

    def catch_up(self, t: float) -> None:
        """Commit the physics steps of every grid instant before ``t``: what a timer at each grid instant would
        have done before an event at ``t``.  At a tie the event comes first, as it did with the timer: a
        periodic event at ``t`` was scheduled one period ago, the grid timer's only 1 ms ago, so it ran
        second (a reading at the tie is the same partial step as the grid's, and an actuator change commits
        that step itself)."""
        self._commit_grid(t, False)

    def _commit_grid(self, t: float, include_t: bool) -> None:
        """The grid steps of the instants before ``t`` (and at ``t`` if ``include_t``)."""
        g = self._grid_next
        if g > t or (g == t and not include_t):
            return
        first, dt, k = self._grid_first, self._grid_dt, self._grid_k
        integrate = self._integrate_to
        while g < t or (include_t and g == t):
            integrate(g)
            k += 1
            g = first + k * dt
        self._grid_k = k
        self._grid_next = g

    def catch_up_to_read(self, t: float) -> None:
        """Before reading the state at ``t``: the grid steps before ``t`` (:meth:`catch_up`), never past the
        present (a look ahead peeks from there, as it did with the timer), and, when the clock is not running
        (a look after the run stopped at ``t``), the step of a grid instant at ``t`` too: its timer had run."""
        now = self.clock.now()
        if t < now:
            self._commit_grid(t, False)
        else:
            self._commit_grid(now, not self.clock.running)

    def advance(self, t: float) -> None:
        """Commit the motion up to ``t``: the grid steps, then a partial step to ``t`` itself."""
        self.catch_up(t)
        self._integrate_to(t)

    # -- to implement ----------------------------------------------------------------------------
    _grid_next = math.inf       # a world without physics steps

    def _integrate_to(self, t: float) -> None:
        """Integrate from ``self.t`` to ``t`` in steps of at most the physics step."""
        raise NotImplementedError

    def kinematics_at(self, t: float):
        """(x, y, th, vx, vy, om, alpha, ax, ay, rpm) of the reference point at ``t`` (body axes for v, a)."""
        raise NotImplementedError

    def truth_force(self) -> tuple[float, float]:
        return 0.0, 0.0

    # -- actuators -------------------------------------------------------------------------------
    def _on_servo_frame(self) -> None:
        self.advance(self.clock.now())
        self.servo.latch()

    def _on_esc_frame(self) -> None:
        now = self.clock.now()
        self.advance(now)
        was_braking = self.esc.braking
        started = self.esc.latch(now)
        if was_braking and not self.esc.braking and self._brake_timer is not None:
            self._brake_timer.cancel()              # reset rule: the brake is abandoned
            self._brake_timer = None
        if started:
            self._brake_timer = self.clock.call_at(self.esc.brake_until, self._on_brake_end)
        self.motor.set_drive(self.esc.output, self.esc.braking)

    def _on_brake_end(self) -> None:
        now = self.clock.now()
        self.advance(now)
        self._brake_timer = None
        if self.esc.end_brake(now):
            self.motor.set_drive(self.esc.output, False)

    def set_lift(self, on: bool) -> None:
        self.advance(self.clock.now())
        self.lift_cmd = bool(on)
        if on:
            self.held = False  # the first lift-on command releases a held world (see HovercraftWorld.held)

    def set_armed(self, armed: bool) -> None:
        """The agent armed (or disarmed) the vehicle: a held world starts moving at arming."""
        if armed and getattr(self, "held", False):
            self.advance(self.clock.now())
            self.held = False

    def encoder_count(self) -> int:
        """Signed cumulative count of the 100 CPR encoder at the present instant."""
        now = self.clock.now()
        self.catch_up_to_read(now)
        h = now - self.t
        revs = self.motor.revs_after(h) if h > 0 else self.motor.revs
        return math.floor(revs * self.truth.encoder_cpr)

    # -- sensors ---------------------------------------------------------------------------------
    def _on_imu_tick(self) -> None:
        # The IMU stamps a sample with its own tick (k * 6.5536 ms), not with when this event ran: on the
        # wall clock events run late, and the stamp must not carry that jitter (on the virtual clock the two
        # are the same number).
        k = self.imu_tick
        self.imu_tick = k + 1
        t = self.imu_tick0 + k * self.imu_period
        x, y, th, _vx, _vy, om, alpha, ax, ay, rpm = self.kinematics_at(max(t, self.t))
        accel, gyro, mag = self.imu.measure(om, alpha, ax, ay, th, x, y, rpm / self.truth.rpm_max)
        cb = self.imu_callback
        if cb is None:
            return
        d = self.imu_read_delay
        sample = ImuSample(t_imu=t, t_read=self.clock.now() + d, accel=accel, gyro=gyro, mag=mag, tick=k)
        if d > 0.0:
            self.clock.call_later(d, self._deliver_imu, sample)
        else:
            cb(sample)

    def _deliver_imu(self, sample: ImuSample) -> None:
        cb = self.imu_callback
        if cb is not None and not self.closed:
            cb(sample)

    def unit_position(self, k: int, x: float, y: float, th: float) -> tuple[float, float]:
        ox, oy = self.cricket_units[k]
        c, s = math.cos(th), math.sin(th)
        return x + c * ox - s * oy, y + s * ox + c * oy

    def _on_chirp(self, k: int) -> None:
        t = self.clock.now()
        x, y, th = self.kinematics_at(t)[:3]
        ux, uy = self.unit_position(k, x, y, th)
        report = self.crickets[k].measure(t, ux, uy)
        t_ready = t - self.chirp_delay + self.slot_s + self.report_delay
        self.clock.call_at(t_ready, self._deliver_cricket, k, report)

    def _deliver_cricket(self, k: int, report) -> None:
        cb = self.cricket_callbacks.get(k)
        if cb is not None and not self.closed:
            cb(report)

    def truth_state(self) -> tuple[float, float, float, float, float, float, float, float]:
        """(x, y, theta, vx, vy, omega, fx, fy) at the clock's present instant."""
        x, y, th, vx, vy, om = self.kinematics_at(self.clock.now())[:6]
        fx, fy = self.truth_force()
        return x, y, th, vx, vy, om, fx, fy


class HovercraftWorld(EmulatedWorld):
    """The HoverDemon: eq. 2.11 driven by the true thrust of the actuator chain, lift and dissipation."""

    def __init__(self, clock, truth: VehicleTruth, room: Room, initial: dict, seed: int,
                 physics_dt: float = PHYSICS_DT) -> None:
        om0 = float(initial.get("omega", 0.0))
        super().__init__(clock, truth, room, seed, initial_rate=om0)
        if not 0.0 < physics_dt <= 0.001:
            raise ValueError(f"physics_dt must be in (0, 1 ms], got {physics_dt}")
        self.dt = physics_dt
        self.body = RigidBody(truth.mass, truth.lever_arm, truth.inertia, truth.dissipation)
        self.thrust = ThrustOfRudder(truth)   # thrust_force (eq. 4.3, 4.4, Fig. 4.5) at the true RPM and angle
        self.body.set_state(initial.get("x", 0.0), initial.get("y", 0.0), initial.get("theta", 0.0),
                            initial.get("vx", 0.0), initial.get("vy", 0.0), om0)
        self.lift_cmd = bool(initial.get("lift", True))
        self.lift = 1.0 if self.lift_cmd else 0.0
        self.fx = self.fy = 0.0
        self.gax = self.gay = 0.0           # ground-friction deceleration in the last step
        self.stuck = False
        # ``held``: time passes but the state stands still (a realtime agent process started seconds before
        # the mission: the world waits at the mission's initial state for the first lift-on command).
        self.held = False
        self._start_grid(physics_dt)
        self._schedule_common()

    # -- integration -----------------------------------------------------------------------------
    def _force_over(self, h: float) -> tuple[float, float]:
        """Thrust held over the next ``h`` s: from the mid-step RPM and rudder angle."""
        rpm = 0.5 * (self.motor.rpm + self.motor.rpm_after(h))
        if rpm == 0.0:
            return 0.0, 0.0
        ang = 0.5 * (self.servo.angle + self.servo.angle_after(h))
        return self.thrust(rpm, ang)

    def _step(self, h: float) -> None:
        # _force_over(h), servo.advance(h) and the motor's new speed, each computed once (the same values)
        motor, servo = self.motor, self.servo
        rpm1 = motor.rpm_after(h)
        ang1 = servo.angle_after(h)
        rpm = 0.5 * (motor.rpm + rpm1)
        if rpm == 0.0:
            fx = fy = 0.0
        else:
            fx, fy = self.thrust(rpm, 0.5 * (servo.angle + ang1))
        ground = 1.0 - self.lift
        body = self.body
        tr = self.truth
        if ground > 1e-9:
            if body.ground_friction_stuck(ground, tr.ground_mu, tr.ground_radius, fx, fy):
                self.stuck = True
                self.gax, self.gay = -fx / tr.mass, -fy / tr.mass
            else:
                self.stuck = False
                body.step(h, fx, fy)
                self.gax, self.gay = body.apply_ground_friction(h, ground, tr.ground_mu, tr.ground_radius)
        else:
            self.stuck = False
            self.gax = self.gay = 0.0
            body.step(h, fx, fy)
        servo.angle = ang1
        motor.advance(h, self.esc.output, rpm1)
        target = 1.0 if self.lift_cmd else 0.0
        if self.lift != target:
            self.lift = target + (self.lift - target) * math.exp(-h / tr.lift_tau)
            if abs(self.lift - target) < 1e-6:
                self.lift = target
        self.fx, self.fy = fx, fy
        self.t += h

    def _integrate_to(self, t: float) -> None:
        if self.held:
            self.t = max(self.t, t)
            return
        dt = self.dt
        while self.t < t:
            h = t - self.t
            if h > dt:
                h = dt
            if h < 1e-12:
                self.t = t
                break
            self._step(h)

    # -- reading the state -----------------------------------------------------------------------
    def kinematics_at(self, t: float):
        self.catch_up_to_read(t)
        body, tr = self.body, self.truth
        h = t - self.t
        if h > 1e-12:
            fx, fy = self._force_over(h)
            if self.stuck and body.ground_friction_stuck(1.0 - self.lift, tr.ground_mu, tr.ground_radius, fx, fy):
                px, py, pi, x, y, th = body.px, body.py, body.pi, body.x, body.y, body.th
            else:
                px, py, pi, x, y, th = body.peek(h, fx, fy)
            rpm = self.motor.rpm_after(h)
        else:
            fx, fy = self.fx, self.fy
            px, py, pi, x, y, th = body.px, body.py, body.pi, body.x, body.y, body.th
            rpm = self.motor.rpm
        m, J = tr.mass, tr.inertia
        vx, vy, om = px / m, py / m, pi / J
        if self.stuck:
            return x, y, th, vx, vy, om, 0.0, 0.0, 0.0, rpm
        nx, ny, tq = fx, fy, -tr.lever_arm * fy
        if body.has_diss:
            dx, dy, tau = dissipative_wrench(vx, vy, om, body.diss)
            nx += dx
            ny += dy
            tq -= tau
        return x, y, th, vx, vy, om, tq / J, nx / m + self.gax, ny / m + self.gay, rpm

    def truth_force(self) -> tuple[float, float]:
        return self.fx, self.fy

    def energy(self) -> float:
        """Kinetic energy (eq. 2.14, J) at the last committed step before the present."""
        self.catch_up_to_read(self.clock.now())
        return self.body.energy()
