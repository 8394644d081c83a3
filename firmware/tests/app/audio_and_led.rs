//! Audio health as the LED and HEARTBEAT show it: booting, running, no audio, clipping.

use propsonar_dialect::propsonar::{MavState, PropsonarStatusFlags};
use propsonar_firmware::led::LedState;
use propsonar_firmware::Port;
use propsonar_time::Instant;

use crate::only;
use crate::support::{Bench, Scene};

#[test]
fn booting_then_running_then_no_audio_when_the_mics_go_quiet() {
    let mut b = Bench::new();
    assert_eq!(b.app.led_state(Instant::ZERO), LedState::Booting);
    b.play(&mut Scene::render(1.0, Some(1.0), 0.02, 21));
    assert_eq!(b.app.led_state(b.now()), LedState::Running);
    // Zeros (a disconnected data line) and then no blocks at all.
    b.play(&mut Scene::silence(1.0));
    assert_eq!(b.app.led_state(b.now()), LedState::NoAudio);
    b.idle(1500.0);
    assert_eq!(b.app.led_state(b.now()), LedState::NoAudio);
    let hb = only!(b.take(Port::Telem), HEARTBEAT);
    assert_eq!(hb.last().map(|(_, m)| m.system_status), Some(MavState::MAV_STATE_CRITICAL));
    // Never any audio: NoAudio once the boot grace period is over.
    let mut quiet = Bench::new();
    quiet.idle(400.0);
    assert_eq!(quiet.app.led_state(quiet.now()), LedState::NoAudio);
}

#[test]
fn clipping_is_counted_per_mic_and_shown() {
    let mut b = Bench::new();
    // Loud enough that the front mic's peaks exceed full scale.
    b.play(&mut Scene::render(1.5, Some(1.0), 2.0, 22));
    assert_eq!(b.app.led_state(b.now()), LedState::Clipping);
    let st = only!(b.take(Port::Telem), PROPSONAR_STATUS);
    let last = &st.last().expect("status").1;
    assert!(last.flags.contains(PropsonarStatusFlags::PROPSONAR_STATUS_FLAGS_CLIPPING));
    assert!(last.clip_count[0] > 0 && last.clip_count[1] > 0, "{:?}", last.clip_count);
    // A quiet second later the LED is back to running.
    b.play(&mut Scene::render(1.5, Some(1.0), 0.02, 23));
    assert_eq!(b.app.led_state(b.now()), LedState::Running);
}

#[test]
fn dma_overruns_are_reported_and_do_not_glue_frames_across_the_gap() {
    let mut b = Bench::new();
    b.play(&mut Scene::render(0.5, Some(1.0), 0.02, 24));
    b.app.on_audio_overrun(3);
    b.play(&mut Scene::render(1.2, Some(1.0), 0.02, 25));
    let msgs = b.take(Port::Telem);
    let st = only!(msgs, PROPSONAR_STATUS);
    assert_eq!(st.last().expect("status").1.dma_overruns, 3);
    // 21 blocks (10 frames + half a frame) before the gap, 51 blocks (25 frames + half) after:
    // the half frame before the gap is dropped, not completed with audio from after it.
    assert_eq!(only!(msgs, DISTANCE_SENSOR).len(), 35);
}
