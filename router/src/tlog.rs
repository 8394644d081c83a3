//! Telemetry logs in MAVProxy's .tlog format: each record is an 8-byte big-endian timestamp in
//! microseconds since the Unix epoch followed by the raw frame, as received. pymavlink reads it.

use std::io::{self, Read, Write};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::mavframe::{FrameHeader, MAX_FRAME_LEN};

/// Bytes of the timestamp before every frame.
const TIMESTAMP_LEN: usize = 8;

/// Appends timestamped frames to a writer.
#[derive(Debug)]
pub struct TlogWriter<W: Write> {
    out: W,
    records: u64,
}

impl<W: Write> TlogWriter<W> {
    pub fn new(out: W) -> Self {
        TlogWriter { out, records: 0 }
    }

    /// Writes one record with an explicit timestamp.
    pub fn record(&mut self, time_us: u64, frame: &[u8]) -> io::Result<()> {
        self.out.write_all(&time_us.to_be_bytes())?;
        self.out.write_all(frame)?;
        self.records += 1;
        Ok(())
    }

    /// Writes one record stamped with the wall clock (as MAVProxy does).
    pub fn record_now(&mut self, frame: &[u8]) -> io::Result<()> {
        // A clock before 1970 is a broken clock; stamp 0 rather than fail the log.
        let now_us = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_micros());
        self.record(u64::try_from(now_us).unwrap_or(u64::MAX), frame)
    }

    pub fn records(&self) -> u64 {
        self.records
    }

    pub fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }

    pub fn into_inner(self) -> W {
        self.out
    }
}

/// Reads the records back (tests, tools); stops at the first incomplete record.
#[derive(Debug)]
pub struct TlogReader<R: Read> {
    input: R,
}

impl<R: Read> TlogReader<R> {
    pub fn new(input: R) -> Self {
        TlogReader { input }
    }

    /// The next (timestamp µs, frame) record, `Ok(None)` at the end of the log.
    pub fn next_record(&mut self) -> io::Result<Option<(u64, Vec<u8>)>> {
        let mut stamp = [0u8; TIMESTAMP_LEN];
        match self.input.read_exact(&mut stamp) {
            Ok(()) => {}
            Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => return Ok(None),
            Err(e) => return Err(e),
        }
        // The frame length is in its header; read the longer v2 header first where needed.
        let mut frame = vec![0u8; 1];
        self.input.read_exact(&mut frame)?;
        let header_len = if frame[0] == crate::mavframe::MAGIC_V1 {
            crate::mavframe::V1_HEADER_LEN
        } else {
            crate::mavframe::V2_HEADER_LEN
        };
        frame.resize(header_len, 0);
        self.input.read_exact(&mut frame[1..])?;
        let header = FrameHeader::parse(&frame)
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
        let len = header.frame_len().min(MAX_FRAME_LEN);
        frame.resize(len, 0);
        self.input.read_exact(&mut frame[header_len..])?;
        Ok(Some((u64::from_be_bytes(stamp), frame)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_round_trip_with_big_endian_stamps() {
        let v1 = [0xFE, 0x09, 0, 1, 1, 0, 4, 0, 0, 0, 2, 3, 0x51, 3, 3, 0xE4, 0xE1];
        let mut writer = TlogWriter::new(Vec::new());
        writer.record(0x0102_0304_0506_0708, &v1).expect("write to memory");
        writer.record(42, &v1).expect("write to memory");
        let bytes = writer.into_inner();
        assert_eq!(&bytes[..8], &[1, 2, 3, 4, 5, 6, 7, 8]);
        assert_eq!(bytes.len(), 2 * (8 + v1.len()));
        let mut reader = TlogReader::new(&bytes[..]);
        assert_eq!(reader.next_record().expect("read"), Some((0x0102_0304_0506_0708, v1.to_vec())));
        assert_eq!(reader.next_record().expect("read"), Some((42, v1.to_vec())));
        assert_eq!(reader.next_record().expect("read"), None);
    }
}
