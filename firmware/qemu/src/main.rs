//! QEMU harness (mps2-an500, Cortex-M7): runs the firmware's estimation pipeline (the same
//! `propsonar_firmware::replay` code the host run uses) over the recorded-frames fixture and
//! prints, per frame, the estimate and the instructions it took. The instruction count comes from
//! SysTick under `-icount shift=0`, calibrated against a loop of known length.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(target_os = "none")]
mod harness {
    #![allow(unsafe_code)] // the calibration loop is inline assembly

    use cortex_m::peripheral::{syst::SystClkSource, SYST};
    use cortex_m_rt::entry;
    use cortex_m_semihosting::{debug, hprintln};
    use propsonar_firmware::fixture::Fixture;
    use propsonar_firmware::replay::Replay;

    static FIXTURE: &[u8] = include_bytes!("../../fixtures/frames.bin");
    /// SysTick is a 24-bit down-counter.
    const SYST_MASK: u32 = 0x00FF_FFFF;
    /// Iterations of the two-instruction calibration loop (2M instructions).
    const CALIBRATION_LOOPS: u32 = 1_000_000;

    fn ticks(start: u32) -> u32 {
        start.wrapping_sub(SYST::get_current()) & SYST_MASK
    }

    /// Runs exactly 2 * n instructions (subs + bne per iteration) plus a constant few.
    fn known_loop(n: u32) {
        // SAFETY: touches only the register it declares.
        unsafe {
            core::arch::asm!("1:", "subs {0}, {0}, #1", "bne 1b", inout(reg) n => _, options(nomem, nostack));
        }
    }

    #[entry]
    fn main() -> ! {
        let mut core = cortex_m::Peripherals::take().unwrap_or_else(|| fail("no core peripherals"));
        let syst = &mut core.SYST;
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(SYST_MASK);
        syst.clear_current();
        syst.enable_counter();

        let start = SYST::get_current();
        known_loop(CALIBRATION_LOOPS);
        let cal_ticks = ticks(start);
        let instr_per_tick = (2 * CALIBRATION_LOOPS) as f32 / cal_ticks as f32;
        hprintln!(
            "calibration loop_instructions {} ticks {} instructions_per_tick {:.4}",
            2 * CALIBRATION_LOOPS,
            cal_ticks,
            instr_per_tick
        );

        let fixture = Fixture::parse(FIXTURE).unwrap_or_else(|_| fail("fixture does not parse"));
        let mut replay = Replay::new(&fixture).unwrap_or_else(|_| fail("replay config rejected"));
        hprintln!("{}", replay.header());
        let mut slots = [0u32; 2 * propsonar_firmware::audio::MAX_FRAME_LEN];
        for i in 0..fixture.frame_count {
            let slots = &mut slots[..2 * fixture.frame_len];
            fixture.frame_slots(i, slots);
            let start = SYST::get_current();
            let line = replay.step(i, fixture.wall_distance_m(i), slots);
            let t = ticks(start);
            let instructions = (t as f32 * instr_per_tick) as u32;
            hprintln!("{} instructions {}", line, instructions);
        }
        debug::exit(debug::EXIT_SUCCESS);
        loop {}
    }

    fn fail(what: &str) -> ! {
        hprintln!("error: {}", what);
        debug::exit(debug::EXIT_FAILURE);
        loop {}
    }

    #[panic_handler]
    fn panic(info: &core::panic::PanicInfo) -> ! {
        hprintln!("panic: {}", info);
        debug::exit(debug::EXIT_FAILURE);
        loop {}
    }
}

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!("propsonar-firmware-qemu runs in qemu-system-arm -M mps2-an500 (scripts/checks/50-firmware.sh)");
    std::process::exit(2);
}
