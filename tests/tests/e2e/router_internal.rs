//! The router service with in-process components only (`InternalLink`, as the controller and the
//! SITL pieces attach): raw frames in, the same bytes out where the rules send them. On tokio's
//! paused clock: every wait is virtual and bounded.

use std::time::Duration;

use propsonar_router::{Router, RouterOptions, ServiceOptions};
use propsonar_tests::{command, eventually, heartbeat, next_frame as next, nothing_within};

fn router() -> Router {
    Router::spawn(ServiceOptions {
        routing: RouterOptions::default(),
        status_interval: Duration::ZERO,
        tlog: None,
    })
}

#[tokio::test(start_paused = true)]
async fn internal_links_exchange_raw_frames_by_the_rules() {
    let router = router();
    let mut controller = router.add_internal_link("controller").await.expect("router runs");
    let mut autopilot = router.add_internal_link("mock-autopilot").await.expect("router runs");
    let mut sensor = router.add_internal_link("sim-sensor").await.expect("router runs");

    // Broadcasts reach everyone else, byte for byte.
    let beat = heartbeat(0, (1, 1));
    autopilot.tx.send(beat.clone()).await.expect("router takes frames");
    assert_eq!(next(&mut controller).await, beat);
    assert_eq!(next(&mut sensor).await, beat);
    let own = heartbeat(0, (1, 191));
    controller.tx.send(own.clone()).await.expect("router takes frames");
    assert_eq!(next(&mut autopilot).await, own);
    assert_eq!(next(&mut sensor).await, own);

    // A command to the autopilot reaches the autopilot only; one to a stranger reaches nobody.
    let arm = command(1, (1, 191), (1, 1), 1.0);
    controller.tx.send(arm.clone()).await.expect("router takes frames");
    assert_eq!(next(&mut autopilot).await, arm);
    controller.tx.send(command(2, (1, 191), (9, 9), 2.0)).await.expect("router takes frames");
    nothing_within(&mut autopilot, Duration::from_millis(200)).await;
    nothing_within(&mut sensor, Duration::ZERO).await;
    nothing_within(&mut controller, Duration::ZERO).await;

    let report = router.handle().counters().await.expect("router runs");
    let controller_counters =
        report.iter().find(|r| r.name == "controller").expect("listed").counters;
    assert_eq!((controller_counters.rx_frames, controller_counters.rx_dropped), (3, 1));
    router.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn dropping_the_sender_detaches_the_link() {
    let router = router();
    let a = router.add_internal_link("a").await.expect("router runs");
    let mut b = router.add_internal_link("b").await.expect("router runs");
    drop(a.tx);
    let handle = router.handle();
    eventually("link a detached", || async {
        !handle.counters().await.expect("router runs").iter().any(|r| r.name == "a")
    })
    .await;
    b.tx.send(heartbeat(0, (2, 1))).await.expect("router takes frames");
    nothing_within(&mut b, Duration::from_millis(100)).await;
    router.shutdown().await;
}
