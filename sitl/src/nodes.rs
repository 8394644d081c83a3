//! The SITL components as router peers: the mock autopilot with its vehicle and sensors
//! (`SitlNode`), and the sensor alone following a real autopilot (`SensorOnlyNode`).

use propsonar_dialect::propsonar::MavMessage;
use propsonar_dialect::MavHeader;

use super::mock_autopilot::MockAutopilot;
use super::sensor::WallSensor;
use super::world::{ACOUSTIC_COMPONENT_ID, RANGEFINDER_COMPONENT_ID};
use propsonar_autopilot::modes::Flavour;
use propsonar_router::node::Component;

/// Wall readings are invalid beyond this heading error from the wall normal (rad): the sensor's
/// beam no longer meets the wall near the normal (60 degrees).
const MAX_WALL_INCIDENCE_RAD: f64 = std::f64::consts::FRAC_PI_3;

/// A sensor and its timing.
#[derive(Debug)]
pub struct SensorSlot {
    pub sensor: Box<dyn WallSensor>,
    pub component_id: u8,
    next_due_s: f64,
    frame_start_s: f64,
}

impl SensorSlot {
    pub fn new(sensor: Box<dyn WallSensor>, component_id: u8) -> Self {
        SensorSlot { sensor, component_id, next_due_s: 0.0, frame_start_s: 0.0 }
    }

    /// The reading(s) due by `now_s` as DISTANCE_SENSOR messages.
    fn poll(
        &mut self,
        now_s: f64,
        distance: &dyn Fn(f64) -> Option<f64>,
        speed_m_s: f64,
        out: &mut Vec<MavMessage>,
    ) {
        while now_s + 1e-9 >= self.next_due_s {
            let t0 = self.frame_start_s;
            self.frame_start_s = self.next_due_s;
            self.next_due_s += self.sensor.period_s();
            if self.next_due_s < now_s - 1.0 {
                // far behind (process stalled): skip ahead instead of catching up
                self.next_due_s = now_s + self.sensor.period_s();
            }
            let Some(d_now) = distance(now_s) else { continue };
            let track = |t: f64| distance(t).unwrap_or(d_now);
            if let Some(r) = self.sensor.measure(t0, now_s, &track, speed_m_s) {
                out.push(self.sensor.message((now_s * 1000.0) as u32, &r));
            }
        }
    }
}

/// The mock autopilot + rangefinder (+ acoustic sensor), wall `wall_north_m` north of the origin.
#[derive(Debug)]
pub struct SitlNode {
    pub autopilot: MockAutopilot,
    pub sensors: Vec<SensorSlot>,
    pub wall_north_m: f64,
    outbox: Vec<((u8, u8), MavMessage)>,
    system_id: u8,
}

impl SitlNode {
    pub fn new(
        autopilot: MockAutopilot,
        sensors: Vec<SensorSlot>,
        wall_north_m: f64,
        system_id: u8,
    ) -> Self {
        SitlNode { autopilot, sensors, wall_north_m, outbox: Vec::new(), system_id }
    }
}

impl Component for SitlNode {
    fn handle_message(&mut self, now_s: f64, header: &MavHeader, message: &MavMessage) {
        self.autopilot.handle_message(now_s, header, message);
    }

    fn tick(&mut self, now_s: f64) {
        self.autopilot.advance(now_s);
        while let Some(m) = self.autopilot.poll_transmit() {
            self.outbox.push(((self.system_id, 1), m));
        }
        let d = self.wall_north_m - self.autopilot.vehicle().position_ned_m()[0];
        let speed = self.autopilot.vehicle().speed_m_s();
        for slot in &mut self.sensors {
            let mut msgs = Vec::new();
            slot.poll(now_s, &|_| Some(d), speed, &mut msgs);
            self.outbox.extend(msgs.into_iter().map(|m| ((self.system_id, slot.component_id), m)));
        }
    }

    fn poll_transmit(&mut self) -> Option<((u8, u8), MavMessage)> {
        if self.outbox.is_empty() {
            None
        } else {
            Some(self.outbox.remove(0))
        }
    }
}

/// The simulated sensor alone, following a real autopilot's LOCAL_POSITION_NED and ATTITUDE: the
/// wall is the plane `north = wall_north_m`; the sensor looks along the vehicle's heading.
#[derive(Debug)]
pub struct SensorOnlyNode {
    pub sensors: Vec<SensorSlot>,
    pub wall_north_m: f64,
    autopilot: Option<(u8, u8)>,
    north_m: Option<(f64, f64)>,
    yaw_rad: f64,
    speed_m_s: f64,
    outbox: Vec<((u8, u8), MavMessage)>,
}

impl SensorOnlyNode {
    pub fn new(sensors: Vec<SensorSlot>, wall_north_m: f64) -> Self {
        SensorOnlyNode {
            sensors,
            wall_north_m,
            autopilot: None,
            north_m: None,
            yaw_rad: 0.0,
            speed_m_s: 0.0,
            outbox: Vec::new(),
        }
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

impl Component for SensorOnlyNode {
    fn handle_message(&mut self, now_s: f64, header: &MavHeader, message: &MavMessage) {
        let Ok(sys) = u8::try_from(header.system_id) else { return };
        match message {
            MavMessage::HEARTBEAT(hb) if Flavour::from_autopilot(hb.autopilot).is_some() => {
                if self.autopilot.is_none() {
                    tracing::info!(system_id = sys, "sensor-only: following this autopilot");
                }
                self.autopilot.get_or_insert((sys, header.component_id));
            }
            MavMessage::LOCAL_POSITION_NED(p)
                if self.autopilot == Some((sys, header.component_id)) =>
            {
                self.north_m = Some((now_s, f64::from(p.x)));
                self.speed_m_s = f64::from(p.vx.hypot(p.vy));
            }
            MavMessage::ATTITUDE(a) if self.autopilot == Some((sys, header.component_id)) => {
                self.yaw_rad = f64::from(a.yaw);
            }
            _ => {}
        }
    }

    fn tick(&mut self, now_s: f64) {
        let (Some((sys, _)), Some((_, north))) = (self.autopilot, self.north_m) else { return };
        let d = Self::distance_along_heading_m(self.wall_north_m, north, self.yaw_rad);
        for slot in &mut self.sensors {
            let mut msgs = Vec::new();
            slot.poll(now_s, &|_| d, self.speed_m_s, &mut msgs);
            // the vehicle's sysid, so QGroundControl shows the sensor (DESIGN.md)
            self.outbox.extend(msgs.into_iter().map(|m| ((sys, slot.component_id), m)));
        }
    }

    fn poll_transmit(&mut self) -> Option<((u8, u8), MavMessage)> {
        if self.outbox.is_empty() {
            None
        } else {
            Some(self.outbox.remove(0))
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
}
