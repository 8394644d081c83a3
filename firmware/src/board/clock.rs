//! Milliseconds since boot from GPT1 free-running at 1 MHz (PERCLK); wraps are folded in on
//! every read, which the main loop does far more often than every 71 minutes.

use teensy4_bsp as bsp;

use bsp::hal::gpt::{ClockSource, Gpt, Mode};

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

    pub fn now_ms(&mut self) -> u32 {
        let count = self.gpt.count();
        self.elapsed_us += u64::from(count.wrapping_sub(self.last_count));
        self.last_count = count;
        (self.elapsed_us / 1000) as u32
    }
}
