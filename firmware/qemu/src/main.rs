//! QEMU harness (mps2-an500, Cortex-M7): runs the firmware's estimation pipeline (the same
//! `propsonar_firmware::replay` code the host run uses) over the recorded-frames fixture and
//! prints, per frame, the estimate and the instructions it took. The instruction count comes from
//! SysTick under `-icount shift=0`, calibrated against a loop of known length.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(target_os = "none")]
mod harness {
    #![allow(unsafe_code)] // the calibration loop is inline assembly; the stack is painted by hand

    use cortex_m::peripheral::{syst::SystClkSource, SYST};
    use cortex_m_rt::entry;
    use cortex_m_semihosting::{debug, hprintln};
    use propsonar_firmware::fixture::Fixture;
    use propsonar_firmware::replay::{self, Replay};

    static FIXTURE: &[u8] = include_bytes!("../../fixtures/frames.bin");
    /// SysTick is a 24-bit down-counter.
    const SYST_MASK: u32 = 0x00FF_FFFF;
    /// Iterations of the two-instruction calibration loop (2M instructions).
    const CALIBRATION_LOOPS: u32 = 1_000_000;
    /// Stack painting: this word everywhere below the current stack pointer, down to the end of
    /// .bss; the lowest word that changed is the deepest the stack went.
    const PAINT: u32 = 0xA5A5_5A5A;
    /// Bytes left unpainted right below the stack pointer (the painting loop's own frame).
    const PAINT_GAP: usize = 256;

    extern "C" {
        /// cortex-m-rt: initial stack pointer (top of RAM) and end of .bss.
        static _stack_start: u32;
        static __ebss: u32;
    }

    /// Paints the free stack; returns the painted range.
    fn paint_stack() -> (usize, usize) {
        let sp = cortex_m::register::msp::read() as usize;
        // SAFETY: [end of .bss, sp - gap) is RAM no one uses yet (no heap; the stack grows down
        // into it only after this function returns).
        unsafe {
            let bottom = (core::ptr::addr_of!(__ebss) as usize + 3) & !3;
            let top = (sp - PAINT_GAP) & !3;
            let mut p = bottom;
            while p < top {
                (p as *mut u32).write_volatile(PAINT);
                p += 4;
            }
            (bottom, top)
        }
    }

    /// Deepest stack use since painting, in bytes below the initial stack pointer.
    fn stack_peak((bottom, top): (usize, usize)) -> usize {
        // SAFETY: reads the painted range only.
        unsafe {
            let mut p = bottom;
            while p < top && (p as *const u32).read_volatile() == PAINT {
                p += 4;
            }
            core::ptr::addr_of!(_stack_start) as usize - p
        }
    }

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
        let painted = paint_stack();
        run();
        hprintln!(
            "stack peak_bytes {} teensy_limit_bytes {}",
            stack_peak(painted),
            propsonar_firmware::memory_layout::STACK_BYTES
        );
        debug::exit(debug::EXIT_SUCCESS);
        loop {}
    }

    /// Everything measured, in its own frame (so main's frame does not hide the app's size).
    #[inline(never)]
    fn run() {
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
        // As the board's main does it: the app in this frame, built by App::new.
        let mut slot = core::mem::MaybeUninit::uninit();
        let mut app = replay::app_for(&fixture, &mut slot);
        let mut replay =
            Replay::new(&mut app, &fixture).unwrap_or_else(|_| fail("replay config rejected"));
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
