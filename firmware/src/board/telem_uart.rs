//! LPUART6 on pins 1 (TX) / 0 (RX), Teensy "Serial1", to the autopilot's TELEM port. Received
//! bytes are moved by the interrupt into a ring (the 4-byte hardware FIFO would overflow while
//! the estimator runs); transmit is polled from the app's queue by the main loop.

use core::cell::RefCell;

use critical_section::Mutex;
use heapless::spsc::Queue;
use teensy4_bsp as bsp;

use bsp::board;
use bsp::hal::lpuart::{self, Lpuart};
use bsp::interrupt;
use propsonar_firmware::TxQueue;

/// Received bytes waiting for the main loop: 23 ms of estimator time at 921600 baud is ~2.1 kB.
const RX_RING_BYTES: usize = 4096;

struct Shared {
    uart: Lpuart,
    rx: Queue<u8, RX_RING_BYTES>,
    rx_dropped: u32,
}

static SHARED: Mutex<RefCell<Option<Shared>>> = Mutex::new(RefCell::new(None));

pub struct TelemUart;

impl TelemUart {
    pub fn new(mut uart: Lpuart) -> Self {
        uart.disable(|uart| {
            uart.set_interrupts(lpuart::Interrupts::RECEIVE_FULL | lpuart::Interrupts::OVERRUN);
        });
        critical_section::with(|cs| {
            SHARED.borrow(cs).replace(Some(Shared { uart, rx: Queue::new(), rx_dropped: 0 }));
        });
        // SAFETY: the handler only touches SHARED inside a critical section.
        unsafe { cortex_m::peripheral::NVIC::unmask(bsp::Interrupt::LPUART6) };
        TelemUart
    }

    /// Applies the TELEM baud rate (from the persisted parameters).
    pub fn set_baud(&mut self, baud: u32) {
        let setting = lpuart::Baud::compute(board::UART_FREQUENCY, baud);
        with_shared(|s| s.uart.disable(|uart| uart.set_baud(&setting)));
    }

    /// Hands everything received since the last call to `sink`.
    pub fn receive(&mut self, mut sink: impl FnMut(&[u8])) {
        let mut chunk = [0u8; 64];
        loop {
            let n = with_shared(|s| {
                let mut n = 0;
                while n < chunk.len() {
                    match s.rx.dequeue() {
                        Some(b) => {
                            chunk[n] = b;
                            n += 1;
                        }
                        None => break,
                    }
                }
                n
            });
            if n == 0 {
                return;
            }
            sink(&chunk[..n]);
        }
    }

    /// Moves queued bytes into the transmit FIFO until it is full.
    pub fn send(&mut self, queue: &mut TxQueue) {
        with_shared(|s| {
            let mut sent = 0;
            for &b in queue.peek() {
                if !s.uart.try_write(b) {
                    break;
                }
                sent += 1;
            }
            queue.consume(sent);
        });
    }
}

fn with_shared<R: Default>(f: impl FnOnce(&mut Shared) -> R) -> R {
    critical_section::with(|cs| SHARED.borrow(cs).borrow_mut().as_mut().map(f).unwrap_or_default())
}

#[imxrt_rt::interrupt]
fn LPUART6() {
    with_shared(|s| {
        while let Ok(Some(b)) = s.uart.try_read() {
            if s.rx.enqueue(b).is_err() {
                s.rx_dropped = s.rx_dropped.wrapping_add(1);
            }
        }
        s.uart.clear_status(lpuart::Status::W1C);
    });
}
