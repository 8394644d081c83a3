//! Teensy 4.0 board bring-up: pins and peripherals in one place (like teensy4-bsp's board
//! module), one file per peripheral. Only built for the microcontroller.
#![allow(unsafe_code)] // register access, DMA buffers and ROM calls; each use says why it holds

mod audio;
mod clock;
mod cpu_load;
mod flash;
mod telem_uart;
mod usb_serial;

use teensy4_bsp as bsp;

use bsp::board;
use propsonar_firmware::{App, Port};
use propsonar_time::Duration;
use usb_device::bus::UsbBusAllocator;

pub use audio::Audio;
pub use clock::Clock;
pub use cpu_load::CpuLoad;
pub use flash::ParamFlash;
pub use telem_uart::TelemUart;
pub use usb_serial::UsbSerial;

/// Audio sample rate: teensy4-bsp configures the audio PLL for MCLK = SAI1_FREQUENCY
/// (~11.29 MHz, the Teensy Audio Library's setting) and we clock the mics at MCLK / 256.
pub const SAMPLE_RATE_HZ: f32 = board::SAI1_FREQUENCY as f32 / 256.0;
/// A panic reboots the sensor: the autopilot sees a gap of ~0.5 s in DISTANCE_SENSOR, which is
/// better than a sensor stuck blinking in flight (no panic is reachable from outside input).
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    cortex_m::peripheral::SCB::sys_reset()
}

/// Time allowed to flush the output queues before a reboot.
const DRAIN_BEFORE_REBOOT: Duration = Duration::from_millis(50);

pub struct Led(board::Led);

impl Led {
    pub fn set(&mut self, on: bool) {
        if on {
            self.0.set()
        } else {
            self.0.clear()
        }
    }
}

pub struct Board {
    pub clock: Clock,
    pub cpu: CpuLoad,
    pub led: Led,
    pub audio: Audio,
    pub telem: TelemUart,
    pub usb: UsbSerial,
    pub flash: ParamFlash,
}

impl Board {
    /// Takes the peripherals (once) and configures everything; audio starts with `audio.start()`.
    pub fn take() -> Self {
        static mut USB_BUS: Option<UsbBusAllocator<bsp::usbd::BusAdapter>> = None;
        let board::Resources {
            pins, mut gpio2, gpt1, lpuart6, usb, mut dma, sai1, iomuxc_gpr, ..
        } = board::t40(board::instances());
        let Some(core) = cortex_m::Peripherals::take() else {
            panic!("core peripherals taken twice");
        };
        let cpu = CpuLoad::new(core.DCB, core.DWT);
        let mut led = Led(board::led(&mut gpio2, pins.p13));
        led.set(true);
        let clock = Clock::new(gpt1);
        let telem = TelemUart::new(board::lpuart(lpuart6, pins.p1, pins.p0, 115_200));
        // SAFETY: `take` runs once (board::instances() panics on a second call), so this is the
        // only reference to USB_BUS ever made.
        let usb = UsbSerial::new(usb, unsafe { &mut *core::ptr::addr_of_mut!(USB_BUS) });
        let Some(channel) = dma[audio::DMA_CHANNEL].take() else {
            panic!("DMA channel taken twice");
        };
        let audio = Audio::new(
            sai1,
            iomuxc_gpr,
            pins.p23,
            bsp::hal::sai::Pins { sync: pins.p20, bclk: pins.p21, data: pins.p8 },
            channel,
        );
        Board { clock, cpu, led, audio, telem, usb, flash: ParamFlash::new() }
    }

    /// Keeps sending for a moment (e.g. the COMMAND_ACK before a reboot).
    pub fn drain_outputs(&mut self, app: &mut App) {
        let until = self.clock.now() + DRAIN_BEFORE_REBOOT;
        while self.clock.now() < until {
            self.usb.poll(|_| {});
            self.telem.send(app.tx_queue(Port::Telem));
            self.usb.send(app.tx_queue(Port::Usb));
        }
    }
}
