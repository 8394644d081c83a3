//! A short wall-hold mission over UDP on 127.0.0.1 (random port): `propsonar mission`'s core on
//! one router, the mock autopilot with the simulated acoustic sensor and rangefinder on another,
//! for both autopilot flavours. Asserts the step metrics and the safety rules. On tokio's paused
//! clock: the mission's 12 s are virtual (loopback datagrams are readable once sent, and the clock
//! only jumps to the next timer when every task is idle), and the deadline is virtual too.

use std::time::Duration;

use propsonar_autopilot::companion::{CompanionCore, Feedback};
use propsonar_autopilot::modes::{companion_custom_mode, hold_custom_mode, Flavour};
use propsonar_autopilot::session::SessionConfig;
use propsonar_control::mission::{Mission, RunnerState};
use propsonar_control::ControllerConfig;
use propsonar_dsp::Method;
use propsonar_router::link::{self, LinkConfig, LinkSpec};
use propsonar_router::node::drive;
use propsonar_router::{Router, RouterOptions, ServiceOptions};
use propsonar_sitl::acoustic_sensor::{AcousticNoise, AcousticSensor};
use propsonar_sitl::mock_autopilot::MockAutopilot;
use propsonar_sitl::nodes::{SensorSlot, SitlNode};
use propsonar_sitl::sensor::RangefinderSensor;
use propsonar_sitl::vehicle::{Vehicle, VehicleParams};
use propsonar_sitl::world::{ACOUSTIC_COMPONENT_ID, RANGEFINDER_COMPONENT_ID};
use propsonar_tests::{free_udp_port, loopback};

const MISSION: &str = r#"
name = "e2e-steps"
initial_distance_m = 0.2
[[segment]]
kind = "step"
distance_m = 0.15
duration_s = 6
[[segment]]
kind = "step"
distance_m = 0.2
duration_s = 6
"#;
const WALL_NORTH_M: f64 = 3.0;
/// The whole flight must end within this (12 s mission + engaging), virtual time.
const DEADLINE: Duration = Duration::from_secs(30);

fn router() -> Router {
    Router::spawn(ServiceOptions {
        routing: RouterOptions::default(),
        status_interval: Duration::ZERO,
        tlog: None,
    })
}

async fn fly(flavour: Flavour) -> (CompanionCore, SitlNode) {
    let mission = Mission::parse(MISSION, "e2e").expect("mission parses");
    let port = free_udp_port();
    let sitl_router = router();
    let companion_router = router();
    link::start(
        LinkConfig::new(LinkSpec::UdpServer { bind: loopback(port) }),
        sitl_router.handle(),
    )
    .await
    .expect("bind the SITL's UDP server on loopback");
    link::start(
        LinkConfig::new(LinkSpec::UdpClient { remote: loopback(port) }),
        companion_router.handle(),
    )
    .await
    .expect("open the companion's UDP client");
    let mut sitl_link = sitl_router.add_internal_link("sitl").await.expect("router runs");
    let mut mission_link =
        companion_router.add_internal_link("mission").await.expect("router runs");
    let vehicle = Vehicle::new(VehicleParams::default(), [WALL_NORTH_M - 0.2, 0.0, -1.5], 0.0, 5);
    let acoustic =
        AcousticSensor::new(Method::Beam, &AcousticNoise::default(), 5).expect("acoustic sensor");
    let mut node = SitlNode::new(
        MockAutopilot::new(flavour, 1, vehicle),
        vec![
            SensorSlot::new(Box::new(RangefinderSensor::new(9)), RANGEFINDER_COMPONENT_ID),
            SensorSlot::new(Box::new(acoustic), ACOUSTIC_COMPONENT_ID),
        ],
        WALL_NORTH_M,
        1,
    )
    .into_node();
    let mut core = CompanionCore::new(
        mission,
        ControllerConfig::default(),
        SessionConfig::default(),
        Feedback::Acoustic,
    )
    .expect("valid controller config");
    {
        let mission_run =
            drive(&mut core, &mut mission_link, Duration::from_millis(50), Some(DEADLINE));
        let sitl_run = drive(
            &mut node,
            &mut sitl_link,
            Duration::from_millis(5),
            Some(DEADLINE + Duration::from_secs(5)),
        );
        tokio::pin!(sitl_run);
        tokio::select! {
            _ = mission_run => {
                // let the hand-back command reach the autopilot
                let _ = tokio::time::timeout(Duration::from_millis(700), &mut sitl_run).await;
            }
            end = &mut sitl_run => panic!("{flavour}: the SITL stopped first: {end:?}"),
        }
    }
    companion_router.shutdown().await;
    sitl_router.shutdown().await;
    (core, node.into_inner())
}

fn check(flavour: Flavour, core: &CompanionCore, node: &SitlNode) {
    let runner = core.runner();
    assert_eq!(runner.state(), RunnerState::Finished, "{flavour}: mission did not finish");
    let m = runner.metrics();
    let sq = m.square.expect("two step windows");
    // judged on the rangefinder readings (DISTANCE_SENSOR, whole cm)
    assert_eq!((sq.steps, sq.steps_not_risen), (2, 0), "{flavour}: {sq:?}");
    assert!(sq.ss_error_mm <= 10.0, "{flavour}: steady-state error {sq:?}");
    assert!(sq.rise_time_s <= 4.6, "{flavour}: rise time {sq:?}");
    assert!(sq.overshoot_pct <= 40.0, "{flavour}: overshoot {sq:?}");
    let min = ControllerConfig::default().min_distance_m;
    let min_commanded = m.min_commanded_distance_m.expect("setpoints were sent");
    assert!(min_commanded >= min - 1e-9, "{flavour}: commanded {min_commanded} m");
    assert!(
        m.min_distance_m.expect("rangefinder logged") >= min,
        "{flavour}: flew inside the minimum"
    );
    // the truth of the simulation: never inside the minimum either
    let d = WALL_NORTH_M - node.autopilot.vehicle().position_ned_m()[0];
    assert!(d > min, "{flavour}: ended {d} m from the wall");
    // engaged in the companion mode, handed back to a hold mode at the end
    let modes: Vec<u32> = node.autopilot.mode_changes().iter().map(|m| m.1).collect();
    assert_eq!(modes.first(), Some(&companion_custom_mode(flavour)), "{flavour}: {modes:?}");
    assert_eq!(modes.last(), Some(&hold_custom_mode(flavour)), "{flavour}: {modes:?}");
    assert!(node.autopilot.armed());
    let c = node.autopilot.counters();
    assert_eq!(
        (c.unsupported_frame, c.body_position_unsupported, c.invalid_mask, c.wrong_target),
        (0, 0, 0, 0),
        "{flavour}: {c:?}"
    );
    assert!(c.applied > 100, "{flavour}: {c:?}");
    if flavour == Flavour::Px4 {
        // streamed >= 1 s at >= 10 Hz before OFFBOARD was accepted
        assert!(c.stored_only >= 10, "{flavour}: {c:?}");
    }
}

#[tokio::test(start_paused = true)]
async fn ardupilot_flies_a_short_mission_over_udp_with_the_acoustic_sensor() {
    let (core, node) = fly(Flavour::ArduPilot).await;
    check(Flavour::ArduPilot, &core, &node);
}

#[tokio::test(start_paused = true)]
async fn px4_flies_a_short_mission_over_udp_with_the_acoustic_sensor() {
    let (core, node) = fly(Flavour::Px4).await;
    check(Flavour::Px4, &core, &node);
}
