//! The persisted record (parameters by name + the free-field calibration) as bytes: versioned,
//! length-checked and CRC-32 protected, so blank, torn or foreign flash contents are rejected and
//! the defaults used. The board decides where the bytes live (src/board/flash.rs).

/// Bytes reserved for the record (two 4 KiB NOR sectors): room for the parameters (49 x 20 B)
/// and a calibration series of up to MAX_CALIBRATION_LEN f32 values.
pub const STORE_CAPACITY: usize = 8 * 1024;
/// Longest calibration series that fits next to the parameters (the firmware's is 1024: half a
/// 2048-sample frame).
pub const MAX_CALIBRATION_LEN: usize = 1536;

const MAGIC: [u8; 4] = *b"PSNR";
const VERSION: u16 = 1;
const HEADER_BYTES: usize = 12;
const CRC_BYTES: usize = 4;
/// Parameter names are MAVLink param_id: at most 16 bytes, NUL padded.
pub const PARAM_NAME_BYTES: usize = 16;
const PARAM_ENTRY_BYTES: usize = PARAM_NAME_BYTES + 4;
const CALIBRATION_HEADER_BYTES: usize = 12;

/// Why stored bytes were not accepted, or a record could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StoreError {
    /// Not a record (erased flash reads 0xFF; anything else without the magic).
    NoRecord,
    /// A record of a version this firmware does not read.
    Version(u16),
    /// Lengths inconsistent with the buffer.
    Length,
    /// Contents changed since written (torn write, bit rot).
    Crc,
    /// The record would not fit STORE_CAPACITY.
    TooLarge,
}

/// What the calibration series was recorded with; it is only valid for the same settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationMeta {
    pub frame_len: u16,
    pub method: u8,
    pub sample_rate_hz: f32,
}

/// A decoded record: views into the stored bytes.
#[derive(Debug, Clone, Copy)]
pub struct Record<'a> {
    params: &'a [u8],
    calibration: Option<(CalibrationMeta, &'a [u8])>,
}

impl<'a> Record<'a> {
    /// (name, value) of every stored parameter.
    pub fn params(&self) -> impl Iterator<Item = (&'a str, f32)> + 'a {
        self.params.chunks_exact(PARAM_ENTRY_BYTES).filter_map(|e| {
            let name = &e[..PARAM_NAME_BYTES];
            let len = name.iter().position(|&b| b == 0).unwrap_or(PARAM_NAME_BYTES);
            let name = core::str::from_utf8(&name[..len]).ok()?;
            Some((name, f32::from_le_bytes([e[16], e[17], e[18], e[19]])))
        })
    }

    pub fn calibration_meta(&self) -> Option<CalibrationMeta> {
        self.calibration.map(|(m, _)| m)
    }

    /// Copies the calibration series into `out`; returns its length (0 if none or too long).
    pub fn calibration_into(&self, out: &mut [f32]) -> usize {
        let Some((_, bytes)) = self.calibration else { return 0 };
        let n = bytes.len() / 4;
        if n > out.len() {
            return 0;
        }
        for (o, b) in out.iter_mut().zip(bytes.chunks_exact(4)) {
            *o = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        }
        n
    }
}

/// Writes a record into `out` and returns its length.
pub fn encode<'n>(
    params: impl Iterator<Item = (&'n str, f32)>,
    calibration: Option<(CalibrationMeta, &[f32])>,
    out: &mut [u8],
) -> Result<usize, StoreError> {
    let cap = out.len().min(STORE_CAPACITY);
    let mut pos = HEADER_BYTES;
    let mut count: u16 = 0;
    for (name, value) in params {
        if pos + PARAM_ENTRY_BYTES > cap || name.len() > PARAM_NAME_BYTES {
            return Err(StoreError::TooLarge);
        }
        let entry = &mut out[pos..pos + PARAM_ENTRY_BYTES];
        entry.fill(0);
        entry[..name.len()].copy_from_slice(name.as_bytes());
        entry[PARAM_NAME_BYTES..].copy_from_slice(&value.to_le_bytes());
        pos += PARAM_ENTRY_BYTES;
        count += 1;
    }
    if let Some((meta, series)) = calibration {
        let need = CALIBRATION_HEADER_BYTES + 4 * series.len();
        if series.len() > MAX_CALIBRATION_LEN || pos + need + CRC_BYTES > cap {
            return Err(StoreError::TooLarge);
        }
        out[pos..pos + 2].copy_from_slice(&(series.len() as u16).to_le_bytes());
        out[pos + 2..pos + 4].copy_from_slice(&meta.frame_len.to_le_bytes());
        out[pos + 4..pos + 8].copy_from_slice(&[meta.method, 0, 0, 0]);
        out[pos + 8..pos + 12].copy_from_slice(&meta.sample_rate_hz.to_le_bytes());
        pos += CALIBRATION_HEADER_BYTES;
        for v in series {
            out[pos..pos + 4].copy_from_slice(&v.to_le_bytes());
            pos += 4;
        }
    }
    if pos + CRC_BYTES > cap {
        return Err(StoreError::TooLarge);
    }
    out[..4].copy_from_slice(&MAGIC);
    out[4..6].copy_from_slice(&VERSION.to_le_bytes());
    out[6..8].copy_from_slice(&count.to_le_bytes());
    out[8..12].copy_from_slice(&((pos - HEADER_BYTES) as u32).to_le_bytes());
    let crc = crc32(&out[..pos]);
    out[pos..pos + CRC_BYTES].copy_from_slice(&crc.to_le_bytes());
    Ok(pos + CRC_BYTES)
}

/// Reads a record written by [`encode`]; anything else is an error, never a panic.
pub fn decode(bytes: &[u8]) -> Result<Record<'_>, StoreError> {
    if bytes.len() < HEADER_BYTES + CRC_BYTES || bytes[..4] != MAGIC {
        return Err(StoreError::NoRecord);
    }
    let version = u16::from_le_bytes([bytes[4], bytes[5]]);
    if version != VERSION {
        return Err(StoreError::Version(version));
    }
    let count = usize::from(u16::from_le_bytes([bytes[6], bytes[7]]));
    let payload = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize;
    let end = HEADER_BYTES.checked_add(payload).ok_or(StoreError::Length)?;
    if end + CRC_BYTES > bytes.len() || count * PARAM_ENTRY_BYTES > payload {
        return Err(StoreError::Length);
    }
    let crc = u32::from_le_bytes([bytes[end], bytes[end + 1], bytes[end + 2], bytes[end + 3]]);
    if crc != crc32(&bytes[..end]) {
        return Err(StoreError::Crc);
    }
    let params_end = HEADER_BYTES + count * PARAM_ENTRY_BYTES;
    let params = &bytes[HEADER_BYTES..params_end];
    let rest = &bytes[params_end..end];
    let calibration = if rest.is_empty() {
        None
    } else {
        if rest.len() < CALIBRATION_HEADER_BYTES {
            return Err(StoreError::Length);
        }
        let n = usize::from(u16::from_le_bytes([rest[0], rest[1]]));
        if rest.len() != CALIBRATION_HEADER_BYTES + 4 * n {
            return Err(StoreError::Length);
        }
        let meta = CalibrationMeta {
            frame_len: u16::from_le_bytes([rest[2], rest[3]]),
            method: rest[4],
            sample_rate_hz: f32::from_le_bytes([rest[8], rest[9], rest[10], rest[11]]),
        };
        Some((meta, &rest[CALIBRATION_HEADER_BYTES..]))
    };
    Ok(Record { params, calibration })
}

/// CRC-32 (IEEE 802.3, reflected, init and final XOR 0xFFFFFFFF), bitwise: the record is
/// written rarely and read once at boot, so speed does not matter.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            let mask = (crc & 1).wrapping_neg();
            crc = (crc >> 1) ^ (0xEDB8_8320 & mask);
        }
    }
    !crc
}

#[cfg(test)]
mod tests {
    use super::*;

    const META: CalibrationMeta =
        CalibrationMeta { frame_len: 2048, method: 0, sample_rate_hz: 44_100.0 };

    #[test]
    fn crc_matches_the_standard_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn round_trip_with_and_without_calibration() {
        let mut buf = [0u8; STORE_CAPACITY];
        let params = [("PS_METHOD", 1.0f32), ("PS_MAX_DIST_M", 4.5)];
        let n = encode(params.iter().copied(), None, &mut buf).expect("fits");
        let rec = decode(&buf[..n]).expect("valid");
        assert_eq!(rec.params().collect::<Vec<_>>(), params);
        assert!(rec.calibration_meta().is_none());

        let series: Vec<f32> = (0..1000).map(|i| i as f32 * 0.25 - 3.0).collect();
        let n = encode(params.iter().copied(), Some((META, &series)), &mut buf).expect("fits");
        let rec = decode(&buf).expect("valid even with trailing bytes");
        assert_eq!(rec.calibration_meta(), Some(META));
        let mut out = vec![0.0; 2000];
        assert_eq!(rec.calibration_into(&mut out), 1000);
        assert_eq!(&out[..1000], &series[..]);
        assert!(n <= STORE_CAPACITY);
    }

    #[test]
    fn blank_foreign_and_damaged_records_are_rejected() {
        assert_eq!(decode(&[0xFF; 64]).err(), Some(StoreError::NoRecord));
        assert_eq!(decode(&[]).err(), Some(StoreError::NoRecord));
        let mut buf = [0u8; 256];
        let n = encode([("A", 1.0f32)].into_iter(), None, &mut buf).expect("fits");
        for i in 0..n {
            let mut bad = buf;
            bad[i] ^= 0x10;
            assert!(decode(&bad[..n]).is_err(), "flipped byte {i} accepted");
        }
        assert_eq!(decode(&buf[..n - 1]).err(), Some(StoreError::Length));
        let mut v2 = buf;
        v2[4] = 2;
        assert_eq!(decode(&v2[..n]).err(), Some(StoreError::Version(2)));
    }

    #[test]
    fn too_much_is_refused() {
        let mut buf = [0u8; STORE_CAPACITY];
        let series = vec![0.0f32; MAX_CALIBRATION_LEN + 1];
        assert_eq!(
            encode(core::iter::empty(), Some((META, &series)), &mut buf),
            Err(StoreError::TooLarge)
        );
        let series = vec![0.0f32; MAX_CALIBRATION_LEN];
        let params: Vec<(&str, f32)> = (0..40).map(|_| ("PS_PARAM_NAME_16", 0.0)).collect();
        assert!(encode(params.into_iter(), Some((META, &series)), &mut buf).is_ok());
        assert_eq!(
            encode([("NAME_LONGER_THAN_16", 0.0f32)].into_iter(), None, &mut buf),
            Err(StoreError::TooLarge)
        );
    }
}
