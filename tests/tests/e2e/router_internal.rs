//! The router service with in-process components only (`InternalLink`, as the controller and the
//! SITL pieces attach): raw frames in, the same bytes out where the rules send them.

use std::time::Duration;

use propsonar_router::{InternalLink, Router, RouterOptions, ServiceOptions};
use propsonar_tests::{command, heartbeat, TIMEOUT};
use tokio::time::timeout;

fn router() -> Router {
    Router::spawn(ServiceOptions {
        routing: RouterOptions::default(),
        status_interval: Duration::ZERO,
        tlog: None,
    })
}

async fn next(link: &mut InternalLink) -> Vec<u8> {
    match timeout(TIMEOUT, link.rx.recv()).await {
        Ok(Some(frame)) => frame.to_vec(),
        Ok(None) => panic!("router closed the link"),
        Err(_) => panic!("no frame within {TIMEOUT:?}"),
    }
}

async fn nothing_within(link: &mut InternalLink, wait: Duration) {
    if let Ok(Some(frame)) = timeout(wait, link.rx.recv()).await {
        panic!("unexpected frame {frame:02X?}");
    }
}

#[tokio::test]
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

#[tokio::test]
async fn dropping_the_sender_detaches_the_link() {
    let router = router();
    let a = router.add_internal_link("a").await.expect("router runs");
    let mut b = router.add_internal_link("b").await.expect("router runs");
    drop(a.tx);
    let handle = router.handle();
    let deadline = tokio::time::Instant::now() + TIMEOUT;
    while handle.counters().await.expect("router runs").iter().any(|r| r.name == "a") {
        assert!(tokio::time::Instant::now() < deadline, "link a never detached");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    b.tx.send(heartbeat(0, (2, 1))).await.expect("router takes frames");
    nothing_within(&mut b, Duration::from_millis(100)).await;
    router.shutdown().await;
}
