//! Fuzzes the firmware's MAVLink input (`App::on_bytes`, host build of the firmware library): a
//! script of raw bytes and frames forged for the messages the sensor acts on (parameter requests
//! and sets, commands) on either port, with time passing (`meta`: port and time step) and the
//! app polled as the board's main loop does. No panic; everything it sends is whole, valid frames
//! of the full dialect; a record it asks to persist boots a new app (flash contents it wrote).
#![no_main]

use std::mem::MaybeUninit;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use propsonar_dialect::{Decoder, MavMessage};
use propsonar_firmware::app::FirmwareEstimator;
use propsonar_firmware::wire::InMessage;
use propsonar_firmware::{App, BoardInfo, Port, TEENSY_SAMPLE_RATE_HZ};
use propsonar_fuzz::Forge;
use propsonar_time::{Duration, Instant};

fn forge() -> &'static Forge {
    static FORGE: OnceLock<Forge> = OnceLock::new();
    FORGE.get_or_init(Forge::of::<InMessage>)
}

fuzz_target!(|data: &[u8]| {
    let board = BoardInfo::teensy40(TEENSY_SAMPLE_RATE_HZ);
    let mut slot: Box<MaybeUninit<FirmwareEstimator>> = Box::new(MaybeUninit::uninit());
    let mut app = App::new(board, &[], &mut slot);
    let mut decoders = [Decoder::<MavMessage>::new(), Decoder::<MavMessage>::new()];
    let mut persisted: Option<Vec<u8>> = None;
    let mut now = Instant::ZERO;
    for piece in forge().script(data) {
        let port = if piece.meta & 1 == 0 { Port::Telem } else { Port::Usb };
        now += Duration::from_millis(150 * u64::from(piece.meta >> 1));
        app.on_bytes(now, port, &piece.bytes);
        if app.poll_timeout().is_some_and(|due| due <= now) {
            app.poll(now);
        }
        if let Some(record) = app.take_persist_request() {
            persisted = Some(record.to_vec());
            app.on_persisted(piece.meta & 2 == 0);
        }
        let _ = app.take_reboot_request();
        for (decoder, port) in decoders.iter_mut().zip([Port::Telem, Port::Usb]) {
            let mut sent = Vec::new();
            app.tx_queue(port).drain_to(&mut sent);
            for event in decoder.feed(&sent) {
                assert!(event.is_ok(), "the app sent an undecodable frame: {event:?}");
            }
            assert_eq!(decoder.stats().skipped_bytes, 0, "the app sent bytes outside frames");
        }
    }
    if let Some(record) = persisted {
        let mut slot: Box<MaybeUninit<FirmwareEstimator>> = Box::new(MaybeUninit::uninit());
        let rebooted = App::new(board, &record, &mut slot);
        assert!(rebooted.poll_timeout().is_some(), "a rebooted app runs its heartbeat");
    }
});
