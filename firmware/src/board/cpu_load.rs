//! Estimator CPU load from the Cortex-M7 cycle counter: cycles spent in the app's audio handling
//! over each second of wall time, as permille (PROPSONAR_STATUS.cpu_load).

use cortex_m::peripheral::{DCB, DWT};

/// Core clock (teensy4-bsp runs the ARM core at 600 MHz): one window per second.
const CYCLES_PER_WINDOW: u32 = teensy4_bsp::board::ARM_FREQUENCY;

pub struct CpuLoad {
    busy: u64,
    window_start: u32,
}

impl CpuLoad {
    pub fn new(mut dcb: DCB, mut dwt: DWT) -> Self {
        dcb.enable_trace();
        DWT::unlock();
        dwt.enable_cycle_counter();
        CpuLoad { busy: 0, window_start: DWT::cycle_count() }
    }

    /// Runs `f`, counting its cycles as busy.
    pub fn measure<R>(&mut self, f: impl FnOnce() -> R) -> R {
        let t0 = DWT::cycle_count();
        let r = f();
        self.busy += u64::from(DWT::cycle_count().wrapping_sub(t0));
        r
    }

    /// The load of the window that just ended (once per second), in permille.
    pub fn take_permille(&mut self) -> Option<u16> {
        let now = DWT::cycle_count();
        let elapsed = now.wrapping_sub(self.window_start);
        if elapsed < CYCLES_PER_WINDOW {
            return None;
        }
        let permille = (self.busy * 1000 / u64::from(elapsed)).min(1000) as u16;
        self.busy = 0;
        self.window_start = now;
        Some(permille)
    }
}
