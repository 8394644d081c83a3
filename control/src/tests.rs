//! Controller tests on virtual time: each safety rule has a test that fails without the rule,
//! and the tracking law is measured against the paper law on a simple pushed plant.

use super::*;

const WALL_NORTH_M: f64 = 1.0;
const DT_S: f64 = 0.05;

/// `t_s` seconds on the test's virtual clock.
fn at(t_s: f64) -> Instant {
    Instant::from_secs_f64(t_s)
}

fn fix(north_m: f64, vn: f64) -> LocalPosition {
    LocalPosition { position_ned_m: [north_m, 0.0, -1.0], velocity_ned_m_s: [vn, 0.0, 0.0] }
}

fn active(config: ControllerConfig, north_m: f64) -> WallHoldController {
    let mut c = WallHoldController::new(config).expect("valid config");
    c.handle_attitude(at(0.0), 0.0);
    c.handle_position(at(0.0), fix(north_m, 0.0));
    c.handle_status(at(0.0), VehicleStatus { armed: true, companion_mode: true });
    c.start(at(0.0));
    assert_eq!(c.state(), EngageState::Active);
    c
}

fn range(distance_m: f64) -> RangeSample {
    RangeSample { distance_m, quality: 90, variance_m2: None }
}

fn events(c: &mut WallHoldController) -> Vec<ControlEvent> {
    std::iter::from_fn(|| c.poll_event()).map(|e| e.event).collect()
}

fn offset(sp: &Setpoint) -> f64 {
    match sp.kind {
        SetpointKind::Position { body_offset_m, .. } => body_offset_m[0],
        SetpointKind::Velocity { .. } => panic!("expected a position setpoint"),
    }
}

/// A first-order vehicle along north: follows the position target with time constant `tau_s`,
/// with a constant push towards the wall that leaves `push_offset_m` of steady-state error.
struct Plant {
    north_m: f64,
    target_m: f64,
    tau_s: f64,
    push_offset_m: f64,
}

impl Plant {
    fn step(&mut self, dt: f64) -> f64 {
        let v = (self.target_m + self.push_offset_m - self.north_m) / self.tau_s;
        self.north_m += v * dt;
        v
    }
    fn apply(&mut self, sp: &Setpoint) {
        if let SetpointKind::Position { body_offset_m, .. } = sp.kind {
            self.target_m = self.north_m + body_offset_m[0];
        }
    }
}

/// Runs a closed loop for `duration_s` with a perfect sensor and returns the final distance.
fn closed_loop(
    c: &mut WallHoldController,
    plant: &mut Plant,
    target_m: f64,
    duration_s: f64,
) -> f64 {
    c.set_target(Target::hold_at(target_m));
    let steps = (duration_s / DT_S) as usize;
    let mut t = 0.0;
    for _ in 0..steps {
        t += DT_S;
        let v = plant.step(DT_S);
        c.handle_position(at(t), fix(plant.north_m, v));
        c.handle_range(at(t), range(WALL_NORTH_M - plant.north_m));
        if let Some(sp) = c.poll_setpoint(at(t)) {
            if let Some(d) = sp.commanded_distance_m {
                assert!(d >= c.config().min_distance_m - 1e-9, "commanded {d} m at t={t}");
            }
            plant.apply(&sp);
        }
    }
    WALL_NORTH_M - plant.north_m
}

#[test]
fn paper_law_is_kp_times_the_error_once_per_estimate() {
    let config = ControllerConfig { law: ControlLaw::Paper, ..Default::default() };
    let kp = config.paper_kp;
    let mut c = active(config, 0.8);
    c.set_target(Target::hold_at(0.12));
    c.handle_range(at(0.1), range(0.2));
    let sp = c.poll_setpoint(at(0.1)).expect("one setpoint per estimate");
    // x_c = Kp (x_t - x_p) = Kp (0.12 - 0.2): a move of Kp * 0.08 towards the wall.
    assert!((offset(&sp) - kp * 0.08).abs() < 1e-9, "offset {}", offset(&sp));
    assert!(c.poll_setpoint(at(0.15)).is_none(), "paper law sends nothing between estimates");
}

#[test]
fn never_commands_inside_the_minimum_distance_even_when_the_target_is() {
    for law in [ControlLaw::Paper, ControlLaw::Tracking] {
        let config = ControllerConfig { law, ..Default::default() };
        let min = config.min_distance_m;
        let mut c = active(config, 0.8);
        let mut plant = Plant { north_m: 0.8, target_m: 0.8, tau_s: 0.5, push_offset_m: 0.0 };
        let final_m = closed_loop(&mut c, &mut plant, 0.02, 20.0);
        assert!(final_m >= min - 0.002, "{law:?}: ended {final_m} m from the wall, min {min}");
        assert!(events(&mut c).iter().any(|e| matches!(e, ControlEvent::TargetClamped { .. })));
    }
}

#[test]
fn backs_off_when_the_wall_turns_out_closer_than_the_minimum() {
    let mut c = active(ControllerConfig::default(), 0.9);
    c.set_target(Target::hold_at(0.1));
    // The sensor says 50 mm: inside the 80 mm minimum. Every setpoint must move away.
    for i in 0..40 {
        let t = f64::from(i) * DT_S;
        c.handle_position(at(t), fix(0.9, 0.0));
        c.handle_range(at(t), range(0.05));
        if let Some(sp) = c.poll_setpoint(at(t)) {
            if sp.hold.is_none() {
                assert!(offset(&sp) < 0.0, "moved towards the wall: {sp:?}");
                let d = sp.commanded_distance_m.expect("wall known");
                assert!(d >= 0.08 - 1e-9, "commanded {d}");
            }
        }
    }
    assert!(events(&mut c).iter().any(|e| matches!(e, ControlEvent::MinDistanceClamped { .. })));
}

#[test]
fn holds_when_estimates_go_stale_and_resumes_after() {
    let mut c = active(ControllerConfig::default(), 0.8);
    c.set_target(Target::hold_at(0.12));
    c.handle_range(at(0.0), range(0.2));
    let sp = c.poll_setpoint(at(0.05)).expect("setpoint");
    assert!(sp.hold.is_none());
    // 0.6 s without an estimate (the vehicle keeps reporting position): hold, no motion to the wall.
    let mut t = 0.05;
    while t < 0.7 {
        t += DT_S;
        c.handle_position(at(t), fix(0.8, 0.0));
    }
    let sp = c.poll_setpoint(at(t)).expect("hold setpoint");
    assert_eq!(sp.hold, Some(HoldReason::EstimateStale));
    assert!(offset(&sp).abs() < 1e-9 && offset(&sp) <= 0.0, "hold must not move: {sp:?}");
    let evs = events(&mut c);
    assert!(evs.contains(&ControlEvent::HoldEntered(HoldReason::EstimateStale)), "{evs:?}");
    c.handle_range(at(t), range(0.2));
    let sp = c.poll_setpoint(at(t + DT_S)).expect("setpoint");
    assert!(sp.hold.is_none());
    assert!(events(&mut c).contains(&ControlEvent::HoldExited));
}

#[test]
fn ignores_low_quality_estimates() {
    let config = ControllerConfig { law: ControlLaw::Paper, ..Default::default() };
    let mut c = active(config, 0.8);
    c.set_target(Target::hold_at(0.12));
    c.handle_range(at(0.0), range(0.2));
    let first = c.poll_setpoint(at(0.0)).expect("setpoint");
    // A low-quality reading claiming the wall is far must not be acted on.
    c.handle_range(at(0.1), RangeSample { distance_m: 0.6, quality: 5, variance_m2: None });
    assert!(c.poll_setpoint(at(0.1)).is_none(), "acted on a quality-5 estimate");
    assert!(events(&mut c)
        .contains(&ControlEvent::EstimateRejected(RejectReason::LowQuality { quality: 5 })));
    // Only low-quality estimates for 0.6 s: hold.
    for i in 0..12 {
        let t = 0.1 + f64::from(i) * DT_S;
        c.handle_position(at(t), fix(0.8, 0.0));
        c.handle_range(at(t), RangeSample { distance_m: 0.6, quality: 5, variance_m2: None });
    }
    let sp = c.poll_setpoint(at(0.7)).expect("hold");
    assert_eq!(sp.hold, Some(HoldReason::EstimateStale));
    assert!(offset(&first) > 0.0);
}

#[test]
fn step_limit_bounds_every_position_setpoint() {
    let config = ControllerConfig { law: ControlLaw::Paper, paper_kp: 1.0, ..Default::default() };
    let max_step = config.max_step_m;
    let mut c = active(config, 0.0);
    c.set_target(Target::hold_at(0.1));
    c.handle_range(at(0.0), range(0.9));
    let sp = c.poll_setpoint(at(0.0)).expect("setpoint");
    assert!((offset(&sp) - max_step).abs() < 1e-9, "offset {}", offset(&sp));
    assert!(events(&mut c).iter().any(|e| matches!(e, ControlEvent::StepLimited { .. })));
}

#[test]
fn speed_limit_bounds_velocity_setpoints() {
    let config = ControllerConfig { output: OutputKind::Velocity, ..Default::default() };
    let v_max = config.max_speed_m_s;
    let mut c = active(config, 0.0);
    c.set_target(Target { distance_m: 0.1, rate_m_s: -5.0 });
    for i in 0..20 {
        let t = f64::from(i) * DT_S;
        c.handle_position(at(t), fix(0.0, 0.0));
        c.handle_range(at(t), range(0.9));
        let sp = c.poll_setpoint(at(t)).expect("setpoint");
        if let SetpointKind::Velocity { forward_m_s, .. } = sp.kind {
            assert!(forward_m_s.abs() <= v_max + 1e-12, "{forward_m_s} m/s");
        }
    }
    assert!(events(&mut c).iter().any(|e| matches!(e, ControlEvent::SpeedLimited { .. })));
}

#[test]
fn stops_commanding_on_mode_change_and_on_disarm() {
    for (status, reason) in [
        (VehicleStatus { armed: true, companion_mode: false }, DisengageReason::ModeChanged),
        (VehicleStatus { armed: false, companion_mode: true }, DisengageReason::Disarmed),
    ] {
        let mut c = active(ControllerConfig::default(), 0.8);
        c.handle_range(at(0.0), range(0.2));
        assert!(c.poll_setpoint(at(0.05)).is_some());
        c.handle_status(at(0.1), status);
        assert_eq!(c.state(), EngageState::Disengaged(reason));
        c.handle_range(at(0.15), range(0.2));
        c.handle_status(at(0.2), VehicleStatus { armed: true, companion_mode: true });
        assert!(c.poll_setpoint(at(0.2)).is_none(), "commanded after {reason:?}");
        assert!(events(&mut c).contains(&ControlEvent::Disengaged(reason)));
    }
}

#[test]
fn primes_with_holds_until_the_autopilot_hands_over() {
    let mut c = WallHoldController::new(ControllerConfig::default()).expect("config");
    c.handle_attitude(at(0.0), 0.3);
    c.handle_position(at(0.0), fix(0.5, 0.0));
    c.handle_status(at(0.0), VehicleStatus { armed: true, companion_mode: false });
    c.start(at(0.0));
    assert_eq!(c.state(), EngageState::Priming);
    let sp = c.poll_setpoint(at(0.1)).expect("priming streams holds");
    assert_eq!(sp.hold, Some(HoldReason::Priming));
    let SetpointKind::Position { target_ned_m, .. } = sp.kind else { panic!("position") };
    assert!((target_ned_m[0] - 0.5).abs() < 1e-9 && target_ned_m[1].abs() < 1e-9);
    c.handle_status(at(1.2), VehicleStatus { armed: true, companion_mode: true });
    assert_eq!(c.state(), EngageState::Active);
}

#[test]
fn holds_when_the_vehicle_position_goes_stale() {
    let mut c = active(ControllerConfig::default(), 0.8);
    c.handle_range(at(0.0), range(0.2));
    assert!(c.poll_setpoint(at(0.0)).expect("setpoint").hold.is_none());
    for i in 1..14 {
        c.handle_range(at(f64::from(i) * DT_S), range(0.2));
    }
    let sp = c.poll_setpoint(at(0.65)).expect("hold");
    assert_eq!(sp.hold, Some(HoldReason::PositionStale));
}

#[test]
fn innovation_gate_keeps_an_outlier_from_moving_the_command() {
    let mut gated = active(ControllerConfig::default(), 0.8);
    gated.set_target(Target::hold_at(0.2));
    for i in 0..40 {
        let t = f64::from(i) * DT_S;
        gated.handle_position(at(t), fix(0.8, 0.0));
        gated.handle_range(at(t), range(0.2));
        gated.poll_setpoint(at(t));
    }
    let t = 40.0 * DT_S;
    gated.handle_position(at(t), fix(0.8, 0.0));
    gated.handle_range(at(t), range(0.5)); // 300 mm outlier: "the wall is far, go forward"
    let sp = gated.poll_setpoint(at(t)).expect("setpoint");
    assert!(offset(&sp).abs() < 0.005, "outlier moved the command by {}", offset(&sp));
    assert!(events(&mut gated)
        .iter()
        .any(|e| matches!(e, ControlEvent::EstimateRejected(RejectReason::Outlier { .. }))));
}

#[test]
fn tracking_law_removes_the_steady_push_error_that_the_paper_law_keeps() {
    let push_offset_m = 0.005;
    let run = |law| {
        let config = ControllerConfig { law, ..Default::default() };
        let mut c = active(config, 0.8);
        let mut plant = Plant { north_m: 0.8, target_m: 0.8, tau_s: 0.6, push_offset_m };
        closed_loop(&mut c, &mut plant, 0.12, 30.0)
    };
    let paper_err = (run(ControlLaw::Paper) - 0.12).abs();
    let tracking_err = (run(ControlLaw::Tracking) - 0.12).abs();
    assert!(paper_err > 0.003, "paper law error {paper_err}");
    assert!(tracking_err < 0.0005, "tracking law error {tracking_err}");
}

#[test]
fn rejects_an_invalid_configuration() {
    let bad = ControllerConfig { min_distance_m: -0.1, ..Default::default() };
    assert!(matches!(WallHoldController::new(bad), Err(ConfigError::OutOfRange { .. })));
}
