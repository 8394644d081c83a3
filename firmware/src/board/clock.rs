//! Time since boot as a [`propsonar_time::Instant`] that never wraps: GPT1 free-runs at 1 MHz
//! (PERCLK) and each read folds the 32-bit count's advance into a 64-bit microsecond total.

use teensy4_bsp as bsp;

use bsp::hal::gpt::{ClockSource, Gpt, Mode};
use propsonar_time::Instant;

/// The clock of the main loop. Only the main loop reads it (`&mut self`; no interrupt handler
/// touches it, so no critical section is needed), and it must read it at least once per wrap of
/// the 32-bit counter (71.6 minutes at 1 MHz): it does so on every pass.
pub struct Clock {
    gpt: Gpt,
    last_count: u32,
    elapsed_us: u64,
}

impl Clock {
    pub fn new(mut gpt: Gpt) -> Self {
        gpt.disable();
        gpt.set_clock_source(ClockSource::PeripheralClock);
        // PERCLK is 1 MHz in teensy4-bsp's clock policy: one count per microsecond.
        const _: () = assert!(bsp::board::PERCLK_FREQUENCY == 1_000_000);
        gpt.set_divider(1);
        gpt.set_mode(Mode::FreeRunning);
        gpt.set_reset_on_enable(true);
        gpt.enable();
        Clock { gpt, last_count: 0, elapsed_us: 0 }
    }

    /// Now: monotonic, microsecond resolution, 584 000 years before the 64-bit total wraps. One
    /// register read, a 32-bit subtraction and a 64-bit add.
    pub fn now(&mut self) -> Instant {
        let count = self.gpt.count();
        // Modular: correct across the counter's wrap as long as reads are < 2^32 us apart.
        self.elapsed_us += u64::from(count.wrapping_sub(self.last_count));
        self.last_count = count;
        Instant::from_micros(self.elapsed_us)
    }
}
