//! A fingerprint of everything the wall-hold controller emits (setpoints bit for bit, events with
//! their times) over scripted runs of both laws and both outputs, recorded before the controller
//! was split into parts: a refactor that changes any output bit changes the fingerprint.
//! Re-recorded once on purpose, for the range guard (holds keep their range in the current frame,
//! the minimum distance is kept from the newest readings too): of the twelve runs, the faulty ones
//! and the paper law's honest position run (its re-engagement hold, by the readings' jitter) moved.

use propsonar_control::{
    ControlLaw, ControllerConfig, Instant, LocalPosition, OutputKind, RangeSample, Setpoint,
    SetpointKind, Target, VehicleStatus, WallHoldController,
};

/// The fingerprint of [`all_runs`] (the unsplit controller's was 14_142_449_583_580_419_306).
const RECORDED_FINGERPRINT: u64 = 10_952_855_135_372_343_320;

/// Control period of the scripted runs (ms).
const TICK_MS: u64 = 50;
/// Ticks per run: 30 s.
const TICKS: u64 = 600;
const WALL_NORTH_M: f64 = 3.0;

/// FNV-1a over 64-bit words.
struct Fingerprint(u64);

impl Fingerprint {
    fn word(&mut self, w: u64) {
        for b in w.to_le_bytes() {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn f64(&mut self, v: f64) {
        self.word(v.to_bits());
    }
    fn text(&mut self, s: &str) {
        s.bytes().for_each(|b| self.word(u64::from(b)));
    }
    fn setpoint(&mut self, sp: &Setpoint) {
        match sp.kind {
            SetpointKind::Position { body_offset_m, target_ned_m } => {
                body_offset_m.iter().chain(&target_ned_m).for_each(|&v| self.f64(v));
            }
            SetpointKind::Velocity { forward_m_s, velocity_ned_m_s } => {
                self.f64(forward_m_s);
                velocity_ned_m_s.iter().for_each(|&v| self.f64(v));
            }
        }
        self.f64(sp.yaw_rad);
        self.f64(sp.commanded_distance_m.unwrap_or(f64::NAN));
        self.text(&format!("{:?}", sp.hold));
    }
}

/// What the sensor does in one scripted run.
#[derive(Clone, Copy)]
enum Script {
    /// Honest readings with a little deterministic jitter, a target step and a sine.
    Honest,
    /// Gaps (stale estimates, stale odometry), outliers and a wall that jumps (reacquisition).
    Faulty,
    /// A forger creeping 5 cm/s after 8 s.
    Creep,
}

fn run(fp: &mut Fingerprint, config: ControllerConfig, script: Script) {
    let mut c = WallHoldController::new(config).expect("valid config");
    let mut north_m = 2.5;
    let mut target_north_m = north_m;
    c.handle_attitude(Instant::ZERO, 0.2);
    for i in 0..TICKS {
        let now = Instant::from_millis(i * TICK_MS);
        let t_s = now.as_secs_f64();
        let v = (target_north_m - north_m) / 0.4;
        north_m += v * (TICK_MS as f64 / 1000.0);
        let odometry_gap = matches!(script, Script::Faulty) && (200..215).contains(&i);
        if !odometry_gap {
            let fix = LocalPosition {
                position_ned_m: [north_m, 0.1 * t_s.sin(), -1.0],
                velocity_ned_m_s: [v, 0.0, 0.0],
            };
            c.handle_position(now, fix);
        }
        if i == 3 {
            c.start(now);
        }
        c.handle_status(now, VehicleStatus { armed: true, companion_mode: i >= 20 && i != 450 });
        if i == 455 {
            c.start(now);
        }
        let jitter_m = 0.003 * ((i * 7919) % 13) as f64 / 13.0;
        let mut distance_m = (WALL_NORTH_M - north_m) / 0.2f64.cos() + jitter_m;
        let mut quality = 90;
        match script {
            Script::Honest => {}
            Script::Faulty => {
                if i % 37 == 0 {
                    distance_m += 0.4;
                }
                if i > 300 {
                    distance_m += 0.15;
                }
                if i % 23 == 0 {
                    quality = 10;
                }
                if i == 100 {
                    distance_m = f64::NAN;
                }
            }
            Script::Creep => distance_m += 0.05 * (t_s - 8.0).max(0.0),
        }
        let estimate_gap = matches!(script, Script::Faulty) && (120..135).contains(&i);
        if !estimate_gap && i % 2 == 0 {
            c.handle_range(now, RangeSample { distance_m, quality, variance_m2: None });
        }
        let target_m = match t_s {
            t if t < 12.0 => 0.4,
            t if t < 20.0 => 0.3 + 0.1 * (t / 3.0).sin(),
            t if t < 24.0 => 0.02, // inside the minimum distance: clamped
            _ => 1.2,              // a long way back: step-limited
        };
        c.set_target(Target { distance_m: target_m, rate_m_s: 0.0 });
        if let Some(sp) = c.poll_setpoint(now) {
            fp.setpoint(&sp);
            if let SetpointKind::Position { body_offset_m, .. } = sp.kind {
                target_north_m = north_m + body_offset_m[0] * 0.2f64.cos();
            } else if let SetpointKind::Velocity { forward_m_s, .. } = sp.kind {
                target_north_m = north_m + forward_m_s * 0.4;
            }
        } else {
            fp.word(u64::MAX);
        }
        fp.f64(c.distance_estimate_m(now).unwrap_or(f64::NAN));
        while let Some(ev) = c.poll_event() {
            fp.word(ev.at.as_nanos());
            fp.text(&format!("{:?}", ev.event));
        }
    }
    fp.text(&format!("{:?} {:?} {:?}", c.state(), c.implausible(), c.plausibility_peak()));
}

fn all_runs() -> u64 {
    let mut fp = Fingerprint(0xcbf2_9ce4_8422_2325);
    for law in [ControlLaw::Tracking, ControlLaw::Paper] {
        for output in [OutputKind::Position, OutputKind::Velocity] {
            for script in [Script::Honest, Script::Faulty, Script::Creep] {
                run(&mut fp, ControllerConfig { law, output, ..Default::default() }, script);
            }
        }
    }
    fp.0
}

#[test]
fn every_output_bit_is_as_recorded_before_the_split() {
    assert_eq!(all_runs(), RECORDED_FINGERPRINT, "the controller's outputs changed");
}
