//! SAI1 receive of two I2S MEMS mics (one data line, left slot = front mic, right = rear) into a
//! DMA ping-pong buffer. The DMA interrupt only records which half is full; the main loop copies
//! that half out and hands it to the app. No audio processing happens here.

use core::sync::atomic::{compiler_fence, AtomicU32, Ordering};

use teensy4_bsp as bsp;

use bsp::hal;
use bsp::hal::dma::channel::{self, Channel};
use bsp::hal::dma::peripheral::Source;
use bsp::hal::sai;
use bsp::interrupt;

/// Stereo frames per DMA half. 1024 frames at 44.1 kHz = 23 ms: the main loop must copy a half
/// out within that time, which is well above the estimator's worst case (see README, CPU share).
pub const BLOCK_FRAMES: usize = 1024;
/// 32-bit I2S slots per half (two slots per stereo frame).
pub const BLOCK_WORDS: usize = BLOCK_FRAMES * 2;
/// Slot width: I2S MEMS mics (ICS-43434 24-bit, SPH0645 18-bit) send MSB first in 32-bit slots,
/// 64 bit clocks per frame.
const SLOT_BITS: u8 = 32;
/// MCLK / BCLK. teensy4-bsp runs MCLK at 256 fs (see SAMPLE_RATE_HZ); 64 bit clocks per frame.
const BCLK_DIVIDER: u32 = 4;
/// RX FIFO watermark: a DMA request as soon as one word waits.
const RX_FIFO_WATERMARK: u32 = 0;

/// eDMA transfer control descriptor of channel n at DMA0 + 0x1000 + 32 n (i.MX RT1060 reference
/// manual, eDMA memory map); DADDR at +0x10, CSR at +0x1C.
const EDMA_TCD_BASE: usize = 0x400E_9000;
const TCD_DADDR_OFFSET: usize = 0x10;
const TCD_CSR_OFFSET: usize = 0x1C;
/// TCD CSR bit INTHALF: interrupt when the major loop is half done.
const TCD_CSR_INTHALF: u16 = 1 << 2;
/// eDMA CINT register (write the channel number to clear its interrupt flag).
const EDMA_CINT: usize = 0x400E_801F;
/// The DMA channel used for SAI1 RX (its interrupt is DMA0_DMA16).
pub const DMA_CHANNEL: usize = 0;

#[repr(C, align(32))]
struct PingPong([u32; 2 * BLOCK_WORDS]);

/// DMA destination. In DTCM (.bss), which the core does not cache, so no cache maintenance.
static mut PING_PONG: PingPong = PingPong([0; 2 * BLOCK_WORDS]);

/// Written by the DMA interrupt: (sequence number << 1) | index of the half that just filled.
static READY: AtomicU32 = AtomicU32::new(u32::MAX);

/// One copied-out half buffer: BLOCK_FRAMES interleaved (front, rear) 32-bit slots.
pub struct Block {
    words: [u32; BLOCK_WORDS],
}

impl Block {
    pub fn words(&self) -> &[u32] {
        &self.words
    }
}

pub struct Audio {
    rx: sai::Rx,
    dma: Channel,
    last_seq: Option<u32>,
    overruns: u32,
    block: Block,
}

impl Audio {
    /// Configures SAI1 RX as I2S master (BCLK pin 21, LRCLK pin 20, data pin 8) and the DMA
    /// channel; nothing runs until [`Audio::start`].
    pub fn new<Mclk, Sync, Bclk, Data>(
        sai1: bsp::ral::sai::SAI1,
        gpr: bsp::ral::iomuxc_gpr::IOMUXC_GPR,
        mclk: Mclk,
        pins: sai::Pins<Sync, Bclk, Data>,
        mut dma: Channel,
    ) -> Self
    where
        Mclk: hal::iomuxc::sai::Pin<hal::iomuxc::consts::U1, Signal = hal::iomuxc::sai::Mclk>,
        Sync: hal::iomuxc::sai::Pin<hal::iomuxc::consts::U1, Signal = hal::iomuxc::sai::RxSync>,
        Bclk: hal::iomuxc::sai::Pin<hal::iomuxc::consts::U1, Signal = hal::iomuxc::sai::RxBclk>,
        Data: hal::iomuxc::sai::Pin<hal::iomuxc::consts::U1>,
        <Data as hal::iomuxc::sai::Pin<hal::iomuxc::consts::U1>>::Signal:
            hal::iomuxc::sai::RxDataSignal<Index = hal::iomuxc::consts::U0>,
    {
        // SAI1's MCLK1 = SAI1_CLK_ROOT (the audio PLL), driven out (pin 23, unused by MEMS mics):
        // with the direction left at "input" the SAI would take MCLK from the pad (what the
        // Teensy Audio Library sets too: MCLK1_SEL 0, MCLK_DIR 1).
        bsp::ral::modify_reg!(bsp::ral::iomuxc_gpr, gpr, GPR1, SAI1_MCLK1_SEL: 0, SAI1_MCLK_DIR: 1);
        let sai = sai::Sai::from_rx(sai1, mclk, pins);
        let mut config = sai::SaiConfig::i2s(sai::bclk_div(BCLK_DIVIDER));
        // MCLK1 = SAI1_CLK_ROOT (audio PLL), not the bus clock.
        config.mclk_source = sai::MclkSource::Select1;
        config.rx_fifo_wm = RX_FIFO_WATERMARK;
        let (_, rx) = sai.split(SLOT_BITS, 2, sai::Packing::None, &config).unwrap_or((None, None));
        let Some(rx) = rx else {
            // Only reachable with an invalid packing, which the constants above rule out.
            panic!("SAI1 RX configuration rejected");
        };

        dma.disable();
        dma.set_disable_on_completion(false);
        dma.set_interrupt_on_completion(true);
        dma.set_channel_configuration(channel::Configuration::enable(rx.source_signal()));
        // SAFETY: the source is SAI1's RDR, valid for the program's life; the destination is a
        // static buffer used by nothing else but `next_block` (read-only, after the DMA wrote it).
        unsafe {
            channel::set_source_hardware(&mut dma, rx.source_address());
            let buffer = &mut *core::ptr::addr_of_mut!(PING_PONG);
            channel::set_destination_linear_buffer(&mut dma, &mut buffer.0);
            dma.set_minor_loop_bytes(core::mem::size_of::<u32>() as u32);
            dma.set_transfer_iterations((2 * BLOCK_WORDS) as u16);
            let csr = (EDMA_TCD_BASE + 32 * DMA_CHANNEL + TCD_CSR_OFFSET) as *mut u16;
            csr.write_volatile(csr.read_volatile() | TCD_CSR_INTHALF);
        }
        Audio { rx, dma, last_seq: None, overruns: 0, block: Block { words: [0; BLOCK_WORDS] } }
    }

    /// Starts the clocks, the DMA and its interrupt.
    pub fn start(&mut self) {
        // SAFETY: the DMA channel is fully configured in `new`.
        unsafe { self.dma.enable() };
        self.rx.enable_source();
        self.rx.set_enable(true);
        // SAFETY: the handler below only touches atomics and the DMA's own flag.
        unsafe { cortex_m::peripheral::NVIC::unmask(bsp::Interrupt::DMA0_DMA16) };
    }

    /// The next full half buffer, copied out, or None. Halves the main loop was too slow for are
    /// counted as overruns, never returned.
    pub fn next_block(&mut self) -> Option<&Block> {
        let ready = READY.load(Ordering::Acquire);
        if ready == u32::MAX {
            return None;
        }
        let (seq, half) = (ready >> 1, (ready & 1) as usize);
        if let Some(last) = self.last_seq {
            if seq == last {
                return None;
            }
            self.overruns += seq.wrapping_sub(last).wrapping_sub(1);
        }
        self.last_seq = Some(seq);
        compiler_fence(Ordering::SeqCst);
        // SAFETY: the DMA is filling the other half right now; volatile reads of ours.
        unsafe {
            let base = core::ptr::addr_of!(PING_PONG.0).cast::<u32>().add(half * BLOCK_WORDS);
            for (i, w) in self.block.words.iter_mut().enumerate() {
                *w = base.add(i).read_volatile();
            }
        }
        // If the DMA came round to this half while we copied, the copy is torn: drop it.
        let after = READY.load(Ordering::Acquire) >> 1;
        if after.wrapping_sub(seq) >= 2 {
            self.overruns += 1;
            return None;
        }
        Some(&self.block)
    }

    /// Half buffers lost since the last call.
    pub fn take_overruns(&mut self) -> u32 {
        core::mem::take(&mut self.overruns)
    }
}

/// DMA channel 0 (and 16) interrupt: half or whole major loop done. Records which half is full,
/// judged from where the DMA writes now (robust against a delayed interrupt).
#[imxrt_rt::interrupt]
fn DMA0_DMA16() {
    // SAFETY: register addresses from the reference manual; CINT is write-only, DADDR read-only
    // here; both belong to the channel this module owns.
    let daddr = unsafe {
        (EDMA_CINT as *mut u8).write_volatile(DMA_CHANNEL as u8);
        ((EDMA_TCD_BASE + 32 * DMA_CHANNEL + TCD_DADDR_OFFSET) as *const u32).read_volatile()
    };
    let start = core::ptr::addr_of!(PING_PONG) as u32;
    let writing_second = daddr >= start + (BLOCK_WORDS * 4) as u32;
    let full_half = if writing_second { 0 } else { 1 };
    let prev = READY.load(Ordering::Relaxed);
    let seq = if prev == u32::MAX { 0 } else { (prev >> 1).wrapping_add(1) & (u32::MAX >> 1) };
    READY.store((seq << 1) | full_half, Ordering::Release);
}
