//! USB CDC-ACM serial (full speed, so usbd-serial's 64-byte packets are compliant): the same
//! MAVLink stream as the TELEM UART, for a companion computer or a ground station on a laptop.

use teensy4_bsp as bsp;

use bsp::usbd::{BusAdapter, EndpointMemory, EndpointState, Speed};
use propsonar_firmware::TxQueue;
use usb_device::bus::UsbBusAllocator;
use usb_device::device::{
    StringDescriptors, UsbDevice, UsbDeviceBuilder, UsbDeviceState, UsbVidPid,
};
use usbd_serial::SerialPort;

/// pid.codes test VID/PID used by the imxrt-rs examples; a product would register its own.
const VID_PID: UsbVidPid = UsbVidPid(0x5824, 0x27dd);
const PRODUCT: &str = "propsonar acoustic rangefinder";
/// Shared endpoint memory; CDC needs a control, an interrupt and two bulk endpoints.
static EP_MEMORY: EndpointMemory<2048> = EndpointMemory::new();
static EP_STATE: EndpointState = EndpointState::max_endpoints();

pub struct UsbSerial {
    device: UsbDevice<'static, BusAdapter>,
    serial: SerialPort<'static, BusAdapter>,
    configured: bool,
}

impl UsbSerial {
    pub fn new(
        usb: bsp::usbd::Instances<1>,
        bus_slot: &'static mut Option<UsbBusAllocator<BusAdapter>>,
    ) -> Self {
        let bus = BusAdapter::with_speed(usb, &EP_MEMORY, &EP_STATE, Speed::LowFull);
        let bus = bus_slot.insert(UsbBusAllocator::new(bus));
        let serial = SerialPort::new(bus);
        let device = UsbDeviceBuilder::new(bus, VID_PID)
            .strings(&[StringDescriptors::default().product(PRODUCT)])
            .map(|b| b.device_class(usbd_serial::USB_CLASS_CDC))
            .and_then(|b| b.max_packet_size_0(64))
            .map(|b| b.build());
        let Ok(device) = device else {
            // Only reachable with invalid constant descriptors above.
            panic!("USB descriptors rejected");
        };
        UsbSerial { device, serial, configured: false }
    }

    /// Services the USB stack and hands received bytes to `sink`.
    pub fn poll(&mut self, mut sink: impl FnMut(&[u8])) {
        if !self.device.poll(&mut [&mut self.serial]) {
            return;
        }
        if self.device.state() != UsbDeviceState::Configured {
            self.configured = false;
            return;
        }
        if !self.configured {
            self.device.bus().configure();
            self.configured = true;
        }
        let mut buf = [0u8; 64];
        while let Ok(n) = self.serial.read(&mut buf) {
            if n == 0 {
                break;
            }
            sink(&buf[..n]);
        }
    }

    /// Writes as much of the queue as the endpoint takes. With no host attached the queue is
    /// simply dropped, so a stale backlog never reaches a host that connects later.
    pub fn send(&mut self, queue: &mut TxQueue) {
        if !self.configured {
            queue.clear();
            return;
        }
        while !queue.peek().is_empty() {
            match self.serial.write(queue.peek()) {
                Ok(n) if n > 0 => queue.consume(n),
                _ => break,
            }
        }
    }
}
