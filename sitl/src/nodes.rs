//! The SITL nodes ([`Node`]s of the router's drivers): the mock autopilot with its vehicle
//! (`SitlNode`), the simulated sensors (`SensorBank`), and the sensor alone following a real
//! autopilot (`SensorOnlyNode`), which asks that autopilot for its position and attitude.

use propsonar_dialect::propsonar::{
    MavCmd, MavMessage, COMMAND_LONG_DATA, GPS_GLOBAL_ORIGIN_DATA, SIM_STATE_DATA,
};
use propsonar_dialect::MavHeader;
use propsonar_dialect::MessageData;

use super::mock_autopilot::MockAutopilot;
use super::sensor::{SensorFrame, WallSensor};
use super::true_state::{TrueFix, TrueState, TruthSource};
use super::truth_report::truth_message;
use super::vehicle::Guidance;
use super::wall_truth::WallTruth;
use super::world::{ACOUSTIC_COMPONENT_ID, RANGEFINDER_COMPONENT_ID};
use propsonar_autopilot::modes::Flavour;
use propsonar_autopilot::session::STREAM_RATE_HZ;
use propsonar_autopilot::streams::{StreamRequester, ATTITUDE_ID, LOCAL_POSITION_NED_ID};
use propsonar_router::node::{
    Duration, Instant, Node, OnPeriod, Outbox, Periodic, PeriodicNode, Sender,
};

/// The simulation step (5 ms): the mock autopilot's message timing and the sensors' sampling run
/// on it (physics steps finer inside the autopilot); sensor frames (33-46 ms) and streams (50 ms)
/// stay on time.
pub const SIM_STEP: Duration = Duration::from_millis(5);

/// Two times closer than this are the same (s): the f64 frame clocks of the sensors.
const TIME_EPSILON_S: f64 = 1e-9;

/// Warn when no autopilot HEARTBEAT arrived this long after start, and again this often (s).
const NO_AUTOPILOT_WARN_S: f64 = 3.0;
const NO_AUTOPILOT_REWARN_S: f64 = 10.0;

/// Wall readings are invalid beyond this heading error from the wall normal (rad): the sensor's
/// beam no longer meets the wall near the normal (60 degrees).
const MAX_WALL_INCIDENCE_RAD: f64 = std::f64::consts::FRAC_PI_3;

/// A sensor and its frame clock (f64 seconds: a sensor's own sample clock, whatever the step).
#[derive(Debug)]
pub struct SensorSlot {
    pub sensor: Box<dyn WallSensor>,
    pub component_id: u8,
    next_due_s: f64,
    frame_start_s: f64,
    /// Keep this many lag bins of every delay series (0: none), with (time s, true distance m).
    keep_delay_bins: usize,
    delay_series: Vec<(f64, f64, Vec<f32>)>,
}

impl SensorSlot {
    pub fn new(sensor: Box<dyn WallSensor>, component_id: u8) -> Self {
        SensorSlot {
            sensor,
            component_id,
            next_due_s: 0.0,
            frame_start_s: 0.0,
            keep_delay_bins: 0,
            delay_series: Vec::new(),
        }
    }

    /// Keeps the first `bins` lag bins of every delay series the sensor computes.
    pub fn keeping_delay_bins(mut self, bins: usize) -> Self {
        self.keep_delay_bins = bins;
        self
    }

    /// The delay series kept: (time s, true distance m, bins).
    pub fn take_delay_series(&mut self) -> Vec<(f64, f64, Vec<f32>)> {
        std::mem::take(&mut self.delay_series)
    }

    /// When the next frame ends (s).
    fn next_due_s(&self) -> f64 {
        self.next_due_s
    }

    /// The reading(s) due by `now` as DISTANCE_SENSOR messages (each after its PROPSONAR_RANGE
    /// where the sensor has one).
    fn poll(
        &mut self,
        now: Instant,
        distance: &dyn Fn(f64) -> Option<f64>,
        speed_m_s: f64,
        out: &mut Vec<MavMessage>,
    ) {
        let now_s = now.as_secs_f64();
        while now_s + TIME_EPSILON_S >= self.next_due_s {
            let t0 = self.frame_start_s;
            self.frame_start_s = self.next_due_s;
            self.next_due_s += self.sensor.period_s();
            if self.next_due_s < now_s - 1.0 {
                // far behind (process stalled): skip ahead instead of catching up
                self.next_due_s = now_s + self.sensor.period_s();
            }
            let Some(d_now) = distance(now_s) else { continue };
            let track = |t: f64| distance(t).unwrap_or(d_now);
            let frame =
                SensorFrame { t0: Instant::from_secs_f64(t0), t1: now, track: &track, speed_m_s };
            let reading = self.sensor.measure(&frame);
            if self.keep_delay_bins > 0 {
                if let Some(mut series) = self.sensor.delay_series() {
                    series.truncate(self.keep_delay_bins);
                    self.delay_series.push((now_s, d_now, series));
                }
            }
            if let Some(r) = reading {
                // full resolution first: a companion then never uses the centimetre copy twice
                if let Some(m) = self.sensor.full_range_message((now_s * 1e6) as u64, &r) {
                    out.push(m);
                }
                out.push(self.sensor.message((now_s * 1000.0) as u32, &r));
            }
        }
    }
}

/// The simulated wall sensors of one vehicle as a node: each reads the world's [`WallTruth`] when
/// its frame is due, sampled on the [`SIM_STEP`] grid, and sends as (vehicle sysid, its compid).
#[derive(Debug)]
pub struct SensorBank {
    pub slots: Vec<SensorSlot>,
    truth: WallTruth,
    system_id: u8,
    outbox: Outbox,
}

impl SensorBank {
    pub fn new(slots: Vec<SensorSlot>, truth: WallTruth, system_id: u8) -> Self {
        SensorBank { slots, truth, system_id, outbox: Outbox::default() }
    }

    /// Takes the readings due at `now`.
    fn sample(&mut self, now: Instant) {
        let truth = &self.truth;
        let speed = truth.speed_m_s();
        for slot in &mut self.slots {
            let mut msgs = Vec::new();
            slot.poll(now, &|t| Some(truth.distance_at_m(t)), speed, &mut msgs);
            for m in msgs {
                self.outbox.push((self.system_id, slot.component_id), m);
            }
        }
    }
}

/// The first [`SIM_STEP`] grid point at which a frame ending at `due_s` is taken.
pub(crate) fn on_step_grid(due_s: f64) -> Instant {
    let step_s = SIM_STEP.as_secs_f64();
    let k = ((due_s - TIME_EPSILON_S) / step_s).ceil().max(0.0);
    let mut t = Instant::ZERO + SIM_STEP.mul_f64(k);
    if t.as_secs_f64() + TIME_EPSILON_S < due_s {
        t += SIM_STEP;
    }
    t
}

impl Node for SensorBank {
    fn handle_message(&mut self, _now: Instant, _header: &MavHeader, _message: &MavMessage) {}

    fn poll_transmit(&mut self) -> Option<(Sender, MavMessage)> {
        self.outbox.pop()
    }

    fn poll_timeout(&self) -> Option<Instant> {
        self.slots.iter().map(|s| on_step_grid(s.next_due_s())).min()
    }

    fn handle_timeout(&mut self, now: Instant) {
        self.sample(now);
    }
}

/// What the world does to the vehicle: gusts, its position estimate moving, a pilot taking over.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Disturbances {
    /// Gusts towards the wall: (start_s, duration_s, acceleration m/s^2 along north).
    pub gusts: Vec<(f64, f64, f64)>,
    /// The autopilot's position estimate moves away from the truth: (start_s, duration_s, north
    /// m), evenly over the duration (PX4 SIH's GPS-based EKF wandered 0.3 m and jumped 0.65 m in
    /// 2 s). A position target held in that frame moves with it, by minus this, truly.
    pub estimate_shifts: Vec<(f64, f64, f64)>,
    /// The pilot switches to position hold at this time (s).
    pub pilot_takeover_s: Option<f64>,
}

impl Disturbances {
    fn gust_m_s2(&self, t_s: f64) -> f64 {
        self.gusts.iter().filter(|&&(a, d, _)| t_s >= a && t_s < a + d).map(|&(_, _, g)| g).sum()
    }

    /// How far the estimate has moved north by `t_s` (m).
    fn estimate_shift_m(&self, t_s: f64) -> f64 {
        self.estimate_shifts
            .iter()
            .map(|&(a, d, m)| m * ((t_s - a) / d.max(f64::MIN_POSITIVE)).clamp(0.0, 1.0))
            .sum()
    }
}

/// The mock autopilot flying its vehicle, wall `wall_north_m` north of the origin, with its
/// sensors, stepped every [`SIM_STEP`]. Publishes the truth for other nodes of a world.
#[derive(Debug)]
pub struct SitlNode {
    pub autopilot: MockAutopilot,
    pub sensors: SensorBank,
    pub wall_north_m: f64,
    pub disturbances: Disturbances,
    truth: WallTruth,
    taken_over: bool,
    /// The estimate shift applied so far (m north).
    estimate_shifted_m: f64,
    min_true_m: f64,
    min_commanded_true_m: f64,
    system_id: u8,
}

impl SitlNode {
    pub fn new(
        autopilot: MockAutopilot,
        sensors: Vec<SensorSlot>,
        wall_north_m: f64,
        system_id: u8,
    ) -> Self {
        let truth = WallTruth::new();
        SitlNode {
            autopilot,
            sensors: SensorBank::new(sensors, truth.clone(), system_id),
            wall_north_m,
            disturbances: Disturbances::default(),
            truth,
            taken_over: false,
            estimate_shifted_m: 0.0,
            min_true_m: f64::INFINITY,
            min_commanded_true_m: f64::INFINITY,
            system_id,
        }
    }

    /// The node a driver runs: stepped every [`SIM_STEP`], the first step one step in (physics
    /// starts at the epoch).
    pub fn into_node(self) -> PeriodicNode<SitlNode> {
        PeriodicNode::new(self, Periodic::new(Instant::ZERO + SIM_STEP, SIM_STEP))
    }

    pub fn with_disturbances(mut self, disturbances: Disturbances) -> Self {
        self.disturbances = disturbances;
        self
    }

    /// The truth this node publishes (for sensor, forger and companion nodes of the same world).
    pub fn truth(&self) -> WallTruth {
        self.truth.clone()
    }

    /// Smallest true wall distance so far (m).
    pub fn min_true_distance_m(&self) -> f64 {
        self.min_true_m
    }

    /// Smallest true wall distance of any position target flown so far (m).
    pub fn min_commanded_true_distance_m(&self) -> f64 {
        self.min_commanded_true_m
    }

    /// One simulation step: physics and streams, the world's disturbances, the truth, sensors.
    fn step(&mut self, now: Instant, outbox: &mut Outbox) {
        let now_s = now.as_secs_f64();
        let ap = &mut self.autopilot;
        ap.advance(now);
        let d = self.wall_north_m - ap.vehicle().position_ned_m()[0];
        self.min_true_m = self.min_true_m.min(d);
        if let Some(t) = self.disturbances.pilot_takeover_s {
            if !self.taken_over && now_s >= t {
                self.taken_over = true;
                ap.pilot_takes_over(now);
            }
        }
        ap.vehicle_mut().set_gust([self.disturbances.gust_m_s2(now_s), 0.0, 0.0]);
        let shift_m = self.disturbances.estimate_shift_m(now_s);
        ap.vehicle_mut().shift_estimate([shift_m - self.estimate_shifted_m, 0.0, 0.0]);
        self.estimate_shifted_m = shift_m;
        if let Guidance::Position { target_ned_m } = ap.vehicle().guidance() {
            let error_north = ap.vehicle().ekf_error_m()[0];
            self.min_commanded_true_m =
                self.min_commanded_true_m.min(self.wall_north_m - (target_ned_m[0] - error_north));
        }
        self.truth.publish(now_s, d, ap.vehicle().speed_m_s(), ap.in_companion_mode());
        while let Some(m) = self.autopilot.poll_transmit() {
            outbox.push((self.system_id, 1), m);
        }
        self.sensors.sample(now);
        while let Some(out) = self.sensors.poll_transmit() {
            outbox.push(out.0, out.1);
        }
    }
}

impl OnPeriod for SitlNode {
    fn handle_message(&mut self, now: Instant, header: &MavHeader, message: &MavMessage) {
        self.autopilot.handle_message(now, header, message);
    }

    fn on_period(&mut self, now: Instant, outbox: &mut Outbox) {
        self.step(now, outbox);
    }
}

/// The simulated sensor alone, following a real autopilot's LOCAL_POSITION_NED and ATTITUDE: the
/// wall is the plane `north = wall_north_m`; the sensor looks along the vehicle's heading.
#[derive(Debug)]
pub struct SensorOnlyNode {
    pub sensors: Vec<SensorSlot>,
    pub wall_north_m: f64,
    /// Follow only this system id's autopilot (None: the first autopilot heard).
    follow_system_id: Option<u8>,
    autopilot: Option<(u8, u8)>,
    streams: StreamRequester,
    next_warn_s: f64,
    north_m: Option<(f64, f64)>,
    yaw_rad: f64,
    speed_m_s: f64,
    /// The simulator's true state, when the autopilot publishes it (SIM_STATE, HIL_STATE_QUATERNION).
    truth: TrueState,
    flavour: Option<Flavour>,
    next_truth_request_s: f64,
    truth_requests: u32,
    next_origin_request_s: f64,
    origin_requests: u32,
    warned_estimate: bool,
    timer: Periodic,
    outbox: Vec<((u8, u8), MavMessage)>,
}

/// Ask ArduPilot for SIM_STATE this often until it arrives (s), this many times at most.
const TRUTH_REQUEST_PERIOD_S: f64 = 2.0;
const MAX_TRUTH_REQUESTS: u32 = 10;
/// SIM_STATE rate asked for (Hz): the sensor's frame rate is 10-20 Hz.
const TRUTH_RATE_HZ: f64 = 50.0;
/// Ask for GPS_GLOBAL_ORIGIN (the local frame's origin) this often until it arrives (s), this many
/// times at most; without it the truth is aligned with the estimate once.
const ORIGIN_REQUEST_PERIOD_S: f64 = 1.0;
const MAX_ORIGIN_REQUESTS: u32 = 30;
/// Without a true state after this long, say that the wall follows the estimate (s).
const TRUTH_WARN_AFTER_S: f64 = 5.0;

impl SensorOnlyNode {
    pub fn new(sensors: Vec<SensorSlot>, wall_north_m: f64) -> Self {
        SensorOnlyNode {
            sensors,
            wall_north_m,
            follow_system_id: None,
            autopilot: None,
            streams: StreamRequester::position_and_attitude(STREAM_RATE_HZ, "sensor-only"),
            next_warn_s: NO_AUTOPILOT_WARN_S,
            north_m: None,
            yaw_rad: 0.0,
            speed_m_s: 0.0,
            truth: TrueState::new(),
            flavour: None,
            next_truth_request_s: f64::NEG_INFINITY,
            truth_requests: 0,
            next_origin_request_s: f64::NEG_INFINITY,
            origin_requests: 0,
            warned_estimate: false,
            timer: Periodic::new(Instant::ZERO, SIM_STEP),
            outbox: Vec::new(),
        }
    }

    /// Where the vehicle is (north, m), its heading and speed: the simulator's truth where the
    /// autopilot publishes it, else its LOCAL_POSITION_NED estimate (with a warning, once).
    fn pose(&mut self, now: Instant) -> Option<(f64, f64, f64)> {
        let now_s = now.as_secs_f64();
        match self.truth.position_ne_m(now) {
            Some((ne, TruthSource::Simulator)) => {
                let yaw = self.truth.yaw_rad().unwrap_or(self.yaw_rad);
                Some((ne[0], yaw, self.truth.speed_m_s()))
            }
            _ => {
                let (t0, north) = self.north_m?;
                if !self.warned_estimate && now_s - t0 >= 0.0 && now_s >= TRUTH_WARN_AFTER_S {
                    self.warned_estimate = true;
                    tracing::warn!(
                        "sensor-only: no true state from the simulator (SIM_STATE / \
                         HIL_STATE_QUATERNION): the wall is placed from LOCAL_POSITION_NED, the \
                         autopilot's estimate, and moves with its errors"
                    );
                }
                Some((north, self.yaw_rad, self.speed_m_s))
            }
        }
    }

    /// Asks ArduPilot for SIM_STATE until it arrives (PX4 SIH sends HIL_STATE_QUATERNION on its
    /// display link unasked).
    fn request_truth(&mut self, now_s: f64, id: (u8, u8)) {
        let (Some((sys, comp)), Some(Flavour::ArduPilot)) = (self.autopilot, self.flavour) else {
            return;
        };
        if self.truth.yaw_rad().is_some()
            || self.truth_requests >= MAX_TRUTH_REQUESTS
            || now_s < self.next_truth_request_s
        {
            return;
        }
        self.truth_requests += 1;
        self.next_truth_request_s = now_s + TRUTH_REQUEST_PERIOD_S;
        self.outbox.push((
            id,
            MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: SIM_STATE_DATA::ID as f32,
                param2: (1e6 / TRUTH_RATE_HZ) as f32,
                command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                target_system: sys,
                target_component: comp,
                ..Default::default()
            }),
        ));
    }

    /// Asks the autopilot for GPS_GLOBAL_ORIGIN (MAV_CMD_REQUEST_MESSAGE) until it arrives: it
    /// places the true state in the autopilot's local frame exactly (both autopilots set it once
    /// their estimator has a position, so the first requests may bring nothing).
    fn request_origin(&mut self, now_s: f64, id: (u8, u8)) {
        let Some((sys, comp)) = self.autopilot else { return };
        if self.truth.has_origin()
            || self.origin_requests >= MAX_ORIGIN_REQUESTS
            || now_s < self.next_origin_request_s
        {
            return;
        }
        self.origin_requests += 1;
        self.next_origin_request_s = now_s + ORIGIN_REQUEST_PERIOD_S;
        if self.origin_requests == MAX_ORIGIN_REQUESTS {
            tracing::warn!(
                "sensor-only: no GPS_GLOBAL_ORIGIN from the autopilot after {MAX_ORIGIN_REQUESTS} \
                 requests: the true state is aligned with its position estimate once, and off by \
                 that estimate's error"
            );
        }
        self.outbox.push((
            id,
            MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: GPS_GLOBAL_ORIGIN_DATA::ID as f32,
                command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
                target_system: sys,
                target_component: comp,
                ..Default::default()
            }),
        ));
    }

    /// Follows only the autopilot of system `system_id`.
    pub fn following(mut self, system_id: u8) -> Self {
        self.follow_system_id = Some(system_id);
        self
    }

    /// The autopilot followed, once its HEARTBEAT was heard.
    pub fn autopilot(&self) -> Option<(u8, u8)> {
        self.autopilot
    }

    /// The sender id for our own requests: the vehicle's sysid and the first sensor's compid.
    fn own_id(&self, system_id: u8) -> (u8, u8) {
        (system_id, self.sensors.first().map_or(ACOUSTIC_COMPONENT_ID, |s| s.component_id))
    }

    /// Distance along the heading from `north` to the wall plane, when the wall is in view.
    pub fn distance_along_heading_m(wall_north_m: f64, north_m: f64, yaw_rad: f64) -> Option<f64> {
        let c = yaw_rad.cos();
        if yaw_rad.abs() > MAX_WALL_INCIDENCE_RAD || c <= 0.0 {
            return None;
        }
        let d = (wall_north_m - north_m) / c;
        (d > 0.0).then_some(d)
    }
}

impl Node for SensorOnlyNode {
    fn handle_message(&mut self, now: Instant, header: &MavHeader, message: &MavMessage) {
        let now_s = now.as_secs_f64();
        let Ok(sys) = u8::try_from(header.system_id) else { return };
        match message {
            MavMessage::HEARTBEAT(hb) => {
                let Some(flavour) = Flavour::from_autopilot(hb.autopilot) else { return };
                if self.autopilot.is_none() && self.follow_system_id.is_none_or(|s| s == sys) {
                    tracing::info!(
                        system_id = sys,
                        component_id = header.component_id,
                        autopilot = %flavour,
                        "sensor-only: following this autopilot"
                    );
                    self.autopilot = Some((sys, header.component_id));
                }
                if self.autopilot == Some((sys, header.component_id)) {
                    self.streams.set_target(sys, header.component_id, flavour);
                    self.flavour = Some(flavour);
                }
            }
            MavMessage::LOCAL_POSITION_NED(p)
                if self.autopilot == Some((sys, header.component_id)) =>
            {
                self.streams.saw(now, LOCAL_POSITION_NED_ID);
                self.truth.handle_local_position(now, p);
                self.north_m = Some((now_s, f64::from(p.x)));
                self.speed_m_s = f64::from(p.vx.hypot(p.vy));
            }
            MavMessage::ATTITUDE(a) if self.autopilot == Some((sys, header.component_id)) => {
                self.streams.saw(now, ATTITUDE_ID);
                self.yaw_rad = f64::from(a.yaw);
            }
            MavMessage::GPS_GLOBAL_ORIGIN(m) if self.autopilot.is_some_and(|(s, _)| s == sys) => {
                if !self.truth.has_origin() {
                    tracing::info!(
                        latitude = m.latitude,
                        longitude = m.longitude,
                        "sensor-only: the autopilot's local origin: the true state is placed in its frame"
                    );
                }
                self.truth.handle_origin(m);
            }
            // the simulator's truth comes from the autopilot's system (SIH: its display link)
            MavMessage::SIM_STATE(m) if self.autopilot.is_some_and(|(s, _)| s == sys) => {
                if let Some(fix) = TrueFix::from_sim_state(m) {
                    self.truth.handle_fix(now, &fix);
                }
            }
            MavMessage::HIL_STATE_QUATERNION(m)
                if self.autopilot.is_some_and(|(s, _)| s == sys) =>
            {
                if let Some(fix) = TrueFix::from_hil_state(m) {
                    self.truth.handle_fix(now, &fix);
                }
            }
            _ => {}
        }
    }

    fn poll_timeout(&self) -> Option<Instant> {
        Some(self.timer.next())
    }

    fn handle_timeout(&mut self, now: Instant) {
        if self.timer.fire(now) {
            self.step(now);
        }
    }

    fn poll_transmit(&mut self) -> Option<(Sender, MavMessage)> {
        (!self.outbox.is_empty()).then(|| self.outbox.remove(0))
    }
}

impl SensorOnlyNode {
    /// One step: stream and truth requests, warnings, and the sensors' readings due.
    fn step(&mut self, now: Instant) {
        let now_s = now.as_secs_f64();
        if let Some((sys, _)) = self.autopilot {
            let id = self.own_id(sys);
            let outbox = &mut self.outbox;
            self.streams.poll(now, |m| outbox.push((id, m)));
            self.request_truth(now_s, id);
            self.request_origin(now_s, id);
        } else if now_s >= self.next_warn_s {
            self.next_warn_s = now_s + NO_AUTOPILOT_REWARN_S;
            tracing::warn!(
                follow_system_id = ?self.follow_system_id,
                "sensor-only: no autopilot HEARTBEAT after {now_s:.0} s: nothing to follow, sending nothing"
            );
        }
        // without a position there is no wall distance; the requester warns when it does not come
        let Some((sys, _)) = self.autopilot else { return };
        let Some((north, yaw_rad, speed_m_s)) = self.pose(now) else { return };
        let true_pose = matches!(self.truth.position_ne_m(now), Some((_, TruthSource::Simulator)));
        let d = Self::distance_along_heading_m(self.wall_north_m, north, yaw_rad);
        for slot in &mut self.sensors {
            let mut msgs = Vec::new();
            slot.poll(now, &|_| d, speed_m_s, &mut msgs);
            // the true distance beside each reading, only while it is the truth (a mission logs it)
            let truth = d.filter(|_| true_pose && !msgs.is_empty());
            // the vehicle's sysid, so QGroundControl shows the sensor (DESIGN.md)
            self.outbox.extend(msgs.into_iter().map(|m| ((sys, slot.component_id), m)));
            if let Some(d) = truth {
                let time_boot_ms = (now_s * 1000.0) as u32;
                self.outbox.push(((sys, slot.component_id), truth_message(time_boot_ms, d)));
            }
        }
    }
}

/// Component ids used by the SITL sensors.
pub const SENSOR_COMPONENT_IDS: [u8; 2] = [RANGEFINDER_COMPONENT_ID, ACOUSTIC_COMPONENT_ID];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wall_distance_along_the_heading() {
        let d = SensorOnlyNode::distance_along_heading_m(5.0, 4.0, 0.0).expect("in view");
        assert!((d - 1.0).abs() < 1e-12);
        let d = SensorOnlyNode::distance_along_heading_m(5.0, 4.0, 0.5).expect("in view");
        assert!((d - 1.0 / 0.5f64.cos()).abs() < 1e-12);
        assert_eq!(SensorOnlyNode::distance_along_heading_m(5.0, 4.0, 1.5), None, "looking away");
        assert_eq!(
            SensorOnlyNode::distance_along_heading_m(5.0, 6.0, 0.0),
            None,
            "behind the wall"
        );
    }

    #[test]
    fn sensor_only_asks_the_followed_autopilot_for_position_and_sends_once_it_comes() {
        use crate::sensor::RangefinderSensor;
        use propsonar_dialect::propsonar::{
            MavAutopilot, MavCmd, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
            LOCAL_POSITION_NED_DATA,
        };
        let slots =
            vec![SensorSlot::new(Box::new(RangefinderSensor::new(1)), RANGEFINDER_COMPONENT_ID)];
        let mut node = SensorOnlyNode::new(slots, 3.0).following(1);
        let hb = |autopilot| {
            MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: MavType::MAV_TYPE_QUADROTOR,
                autopilot,
                base_mode: MavModeFlag::empty(),
                system_status: MavState::MAV_STATE_STANDBY,
                mavlink_version: 3,
            })
        };
        let from = |s, c| MavHeader { system_id: s, component_id: c, sequence: 0 };
        // another vehicle's autopilot is not followed
        node.handle_message(
            Instant::from_secs_f64(0.0),
            &from(2, 1),
            &hb(MavAutopilot::MAV_AUTOPILOT_PX4),
        );
        assert_eq!(node.autopilot(), None);
        node.handle_message(
            Instant::from_secs_f64(0.0),
            &from(1, 1),
            &hb(MavAutopilot::MAV_AUTOPILOT_PX4),
        );
        assert_eq!(node.autopilot(), Some((1, 1)));
        node.handle_timeout(Instant::from_secs_f64(0.01));
        let sent: Vec<_> = std::iter::from_fn(|| node.poll_transmit()).collect();
        assert!(sent.iter().any(|(id, m)| *id == (1, RANGEFINDER_COMPONENT_ID)
            && matches!(m, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL && c.target_system == 1 && c.param1 == 32.0)));
        assert!(
            sent.iter().all(|(_, m)| !matches!(m, MavMessage::DISTANCE_SENSOR(_))),
            "no position yet"
        );
        let pos = MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            x: 2.7,
            ..Default::default()
        });
        node.handle_message(Instant::from_secs_f64(0.05), &from(1, 1), &pos);
        node.handle_timeout(Instant::from_secs_f64(0.1));
        let sent: Vec<_> = std::iter::from_fn(|| node.poll_transmit()).collect();
        assert!(sent.iter().any(|(_, m)| matches!(m, MavMessage::DISTANCE_SENSOR(_))), "{sent:?}");
    }

    /// Against ArduPilot SITL: SIM_STATE is asked for, and once it arrives the wall distance comes
    /// from the true position, not from LOCAL_POSITION_NED (which here wanders 0.4 m off after the
    /// frames were aligned, as SIH's estimate can).
    #[test]
    fn sensor_only_uses_the_true_state_when_the_simulator_publishes_it() {
        use crate::sensor::RangefinderSensor;
        use propsonar_dialect::propsonar::{
            MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA, LOCAL_POSITION_NED_DATA,
        };
        let slots =
            vec![SensorSlot::new(Box::new(RangefinderSensor::new(1)), RANGEFINDER_COMPONENT_ID)];
        let mut node = SensorOnlyNode::new(slots, 3.0).following(1);
        let from = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
        let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        });
        node.handle_message(Instant::from_secs_f64(0.0), &from, &hb);
        node.handle_timeout(Instant::from_secs_f64(0.01));
        let sent: Vec<_> = std::iter::from_fn(|| node.poll_transmit()).collect();
        assert!(sent.iter().any(|(_, m)| matches!(m, MavMessage::COMMAND_LONG(c)
            if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL && c.param1 == SIM_STATE_DATA::ID as f32)));
        // aligned at 2.0 m north (1.0 m from the wall)
        let pos =
            |x| MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA { x, ..Default::default() });
        node.handle_message(Instant::from_secs_f64(0.02), &from, &pos(2.0));
        let lat_e7_per_m = 1e7 / (6_378_137.0 * std::f64::consts::PI / 180.0);
        let sim = |north_m: f64| {
            MavMessage::SIM_STATE(SIM_STATE_DATA {
                lat_int: -353_632_610 + (north_m * lat_e7_per_m).round() as i32,
                lon_int: 1_491_652_299,
                ..Default::default()
            })
        };
        node.handle_message(Instant::from_secs_f64(0.03), &from, &sim(0.0));
        let mut last_cm = None;
        for i in 1..=60 {
            let t = 0.03 + 0.05 * f64::from(i);
            // the vehicle holds still; its estimate drifts 0.4 m north
            node.handle_message(Instant::from_secs_f64(t), &from, &pos(2.4));
            node.handle_message(Instant::from_secs_f64(t), &from, &sim(0.0));
            node.handle_timeout(Instant::from_secs_f64(t));
            for (_, m) in std::iter::from_fn(|| node.poll_transmit()) {
                if let MavMessage::DISTANCE_SENSOR(d) = m {
                    last_cm = Some(d.current_distance);
                }
            }
        }
        // still truly 1.0 m from the wall (the estimate would say 0.6 m; rangefinder noise ~1 cm)
        let cm = last_cm.expect("a DISTANCE_SENSOR");
        assert!((97..=103).contains(&cm), "{cm} cm");
    }
}
