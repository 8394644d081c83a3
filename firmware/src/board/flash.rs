//! Parameter and calibration persistence in the Teensy 4.0's QSPI NOR flash through the i.MX
//! RT1060 boot ROM's FlexSPI NOR API. The record lives in the EEPROM-emulation area above the
//! 1984 KiB program region, so it survives reflashing; the last 4 KiB (PJRC's restore program)
//! is never touched. Code runs from ITCM (imxrt-rt), so nothing executes from flash meanwhile.

use propsonar_firmware::storage::STORE_CAPACITY;

/// FlexSPI AHB window of the boot flash.
const FLASH_BASE: u32 = 0x6000_0000;
/// Start of the parameter record: 1984 KiB into the 2 MiB flash, right after the program
/// region teensy4-bsp links for (`from_flexspi(.., 1984 * 1024)`).
const STORE_OFFSET: u32 = 1984 * 1024;
/// NOR sector (erase unit) and page (program unit) of the W25Q16JV.
const SECTOR_BYTES: u32 = 4096;
const PAGE_BYTES: usize = 256;
/// Sectors reserved: the record plus margin, below PJRC's restore program at offset 0x1FF000.
const STORE_SECTORS: u32 = (STORE_CAPACITY as u32).div_ceil(SECTOR_BYTES);
const _: () = assert!(STORE_OFFSET + STORE_SECTORS * SECTOR_BYTES <= 0x1F_F000);
const _: () = assert!(STORE_CAPACITY % PAGE_BYTES == 0);

/// Address of the ROM API tree pointer (i.MX RT1060 reference manual, "ROM APIs").
const ROM_API_TREE: usize = 0x0020_001C;
/// serial_nor_config_option_t option0: tag 0xC, QuadSPI NOR, 60 MHz (conservative; nothing is
/// executed from flash after boot, so read speed does not matter).
const NOR_OPTION0_QUAD_60MHZ: u32 = 0xC000_0003;
/// kStatus_Success of the ROM.
const ROM_STATUS_SUCCESS: i32 = 0;

#[repr(C)]
struct RomTree {
    version: u32,
    copyright: *const u8,
    run_bootloader: extern "C" fn(*mut u8),
    reserved0: *const u32,
    flexspi_nor: *const FlexspiNorDriver,
}

#[repr(C)]
struct FlexspiNorDriver {
    version: u32,
    init: extern "C" fn(u32, *mut NorConfig) -> i32,
    program: extern "C" fn(u32, *mut NorConfig, u32, *const u32) -> i32,
    erase_all: extern "C" fn(u32, *mut NorConfig) -> i32,
    erase: extern "C" fn(u32, *mut NorConfig, u32, u32) -> i32,
    read: extern "C" fn(u32, *mut NorConfig, *mut u32, u32, u32) -> i32,
    clear_cache: extern "C" fn(u32),
    xfer: extern "C" fn(u32, *mut u8) -> i32,
    update_lut: extern "C" fn(u32, u32, *const u32, u32) -> i32,
    get_config: extern "C" fn(u32, *mut NorConfig, *mut [u32; 2]) -> i32,
}

/// flexspi_nor_config_t: 512 bytes, filled by the ROM's get_config.
#[repr(C, align(4))]
struct NorConfig([u8; 512]);

pub struct ParamFlash {
    config: NorConfig,
    ready: bool,
}

impl ParamFlash {
    pub fn new() -> Self {
        ParamFlash { config: NorConfig([0; 512]), ready: false }
    }

    /// The stored record as it is in flash (erased flash reads 0xFF; the app validates it).
    pub fn stored(&self) -> &'static [u8] {
        // SAFETY: the region is memory-mapped, read-only here, and inside the 2 MiB flash.
        unsafe {
            core::slice::from_raw_parts((FLASH_BASE + STORE_OFFSET) as *const u8, STORE_CAPACITY)
        }
    }

    fn driver() -> &'static FlexspiNorDriver {
        // SAFETY: the ROM tree is at a fixed ROM address on every i.MX RT1060.
        unsafe { &*(*(*(ROM_API_TREE as *const *const RomTree))).flexspi_nor }
    }

    /// Erases the record's sectors and programs `image` (at most STORE_CAPACITY bytes), with
    /// interrupts off. The audio DMA keeps running; the half buffers missed meanwhile are
    /// counted as overruns by the audio module. Returns false if the ROM reports an error.
    pub fn store(&mut self, image: &[u8]) -> bool {
        if image.len() > STORE_CAPACITY {
            return false;
        }
        let drv = Self::driver();
        cortex_m::interrupt::free(|_| {
            if !self.ready {
                let mut option = [NOR_OPTION0_QUAD_60MHZ, 0];
                if (drv.get_config)(0, &mut self.config, &mut option) != ROM_STATUS_SUCCESS
                    || (drv.init)(0, &mut self.config) != ROM_STATUS_SUCCESS
                {
                    return false;
                }
                self.ready = true;
            }
            if (drv.erase)(0, &mut self.config, STORE_OFFSET, STORE_SECTORS * SECTOR_BYTES)
                != ROM_STATUS_SUCCESS
            {
                return false;
            }
            let mut page = [0u32; PAGE_BYTES / 4];
            for (i, chunk) in image.chunks(PAGE_BYTES).enumerate() {
                let mut bytes = [0xFFu8; PAGE_BYTES];
                bytes[..chunk.len()].copy_from_slice(chunk);
                for (w, b) in page.iter_mut().zip(bytes.chunks_exact(4)) {
                    *w = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                }
                let addr = STORE_OFFSET + (i * PAGE_BYTES) as u32;
                if (drv.program)(0, &mut self.config, addr, page.as_ptr()) != ROM_STATUS_SUCCESS {
                    return false;
                }
            }
            (drv.clear_cache)(0);
            // The core may hold the old contents in its data cache.
            // SAFETY: invalidating cache lines of a read-only flash window is harmless.
            unsafe {
                let mut scb = cortex_m::Peripherals::steal().SCB;
                scb.invalidate_dcache_by_address(
                    (FLASH_BASE + STORE_OFFSET) as usize,
                    STORE_CAPACITY,
                );
            }
            true
        })
    }
}
