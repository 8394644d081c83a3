//! Teensy 4.0 entry point: wires the board (src/board/) to the host-tested app (the library).
//! Nothing here decides anything: audio blocks, received bytes and time go in, bytes and the LED
//! come out. On the host this binary only says where it runs.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(target_os = "none")]
mod board;

#[cfg(target_os = "none")]
#[imxrt_rt::entry]
fn main() -> ! {
    use propsonar_firmware::{App, BoardInfo, Port};

    let mut hw = board::Board::take();
    // The estimator's storage and the app live in this frame (the stack is in DTCM; see
    // memory_layout.rs for its size, which the QEMU harness checks against the same code).
    let mut estimator_slot = core::mem::MaybeUninit::uninit();
    let mut app = App::new(
        BoardInfo::teensy40(board::SAMPLE_RATE_HZ),
        hw.flash.stored(),
        &mut estimator_slot,
    );
    hw.telem.set_baud(app.telem_baud());
    hw.audio.start();

    loop {
        let now = hw.clock.now();
        hw.led.set(app.led_on(now));

        while let Some(block) = hw.audio.next_block() {
            hw.cpu.measure(|| app.on_audio(now, block.words()));
        }
        if let Some(permille) = hw.cpu.take_permille() {
            app.set_cpu_load(permille);
        }
        let lost = hw.audio.take_overruns();
        if lost > 0 {
            app.on_audio_overrun(lost);
        }

        hw.telem.receive(|bytes| app.on_bytes(now, Port::Telem, bytes));
        hw.usb.poll(|bytes| app.on_bytes(now, Port::Usb, bytes));

        // Only when something is due (host-tested: polling at the timeouts alone sends what
        // polling all the time does). The loop itself keeps spinning rather than WFI: USB and
        // the TELEM transmitter are polled from here, not interrupt driven.
        let now = hw.clock.now();
        if app.poll_timeout().is_some_and(|t| t <= now) {
            app.poll(now);
        }

        hw.telem.send(app.tx_queue(Port::Telem));
        hw.usb.send(app.tx_queue(Port::Usb));

        if let Some(image) = app.take_persist_request() {
            let ok = hw.flash.store(image);
            app.on_persisted(ok);
        }
        if app.take_reboot_request() {
            // Let the COMMAND_ACK leave before the reset.
            hw.drain_outputs(&mut app);
            cortex_m::peripheral::SCB::sys_reset();
        }
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!(
        "propsonar-firmware runs on a Teensy 4.0: build it with scripts/build-firmware.sh \
         (the app logic is the propsonar_firmware library, tested on the host)"
    );
    std::process::exit(2);
}
