//! Replays the recorded-frames fixture through the app exactly as the board feeds it (I2S slots,
//! time, poll, queues drained), one fixture frame per step. Shared by the QEMU harness and the host
//! run (examples/fixture_host.rs) so the two print comparable lines.

use core::fmt;

use propsonar_dsp::Estimate;

use core::mem::MaybeUninit;

use crate::app::{App, BoardInfo, FirmwareEstimator, Port, TEENSY_SAMPLE_RATE_HZ};
use crate::fixture::Fixture;
use crate::params::{idx, Params};
use propsonar_time::Instant;

use propsonar_dialect::params as table;
use propsonar_dialect::propsonar::{MavMessage, PARAM_SET_DATA};
use propsonar_dialect::{FrameWriter, MAX_FRAME_LEN};

/// Nanoseconds per second (the replay's clock from sample counts).
const NANOS_PER_S: u64 = 1_000_000_000;

/// The ground station identity the replay's PARAM_SET comes from (QGroundControl's).
const GCS_SYSID: u8 = 255;
const GCS_COMPID: u8 = 190;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplayError {
    /// The fixture's frame length is not the one the default parameters use.
    FrameLen { fixture: usize, app: usize },
}

pub struct Replay<'a, 'e> {
    app: &'a mut App<'e>,
    /// One fixture frame's duration in whole nanoseconds (the replay's clock).
    frame_nanos: u64,
    sample_rate_hz: f32,
    frame_len: usize,
    tx_bytes: usize,
}

impl fmt::Debug for Replay<'_, '_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Replay").field("frame_len", &self.frame_len).finish_non_exhaustive()
    }
}

/// The header line both runs print: the config, and the rate the same config gives on the board.
#[derive(Debug, Clone, Copy)]
pub struct Header {
    method: &'static str,
    extraction: &'static str,
    frame_len: usize,
    hop_len: usize,
    sample_rate_hz: f32,
    board_hop_len: usize,
}

impl fmt::Display for Header {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let board_rate = TEENSY_SAMPLE_RATE_HZ / self.board_hop_len as f32;
        write!(
            f,
            "config method {} extraction {} frame_len {} hop_len {} sample_rate_hz {:.0} board_hop_len {} board_rate_hz {:.3}",
            self.method, self.extraction, self.frame_len, self.hop_len, self.sample_rate_hz, self.board_hop_len, board_rate
        )
    }
}

/// One frame's result line.
#[derive(Debug, Clone, Copy)]
pub struct Line {
    pub frame: usize,
    pub wall_m: f32,
    pub estimate: Option<Estimate>,
}

impl fmt::Display for Line {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let e = self.estimate.unwrap_or_default();
        write!(
            f,
            "frame {} wall_m {:.4} distance_m {:.6} delay_s {:.9} quality {} detected {}",
            self.frame,
            self.wall_m,
            e.distance_m,
            e.delay_s,
            e.quality,
            u8::from(e.detected)
        )
    }
}

/// The app the replay runs: default parameters at the fixture's sample rate, no stored record.
/// Built by the caller exactly as the board's main builds its app (in the caller's frame), so the
/// QEMU harness's stack measurement sees the board's construction path.
pub fn app_for<'e>(
    fixture: &Fixture<'_>,
    estimator_slot: &'e mut MaybeUninit<FirmwareEstimator>,
) -> App<'e> {
    App::new(BoardInfo { sample_rate_hz: fixture.sample_rate_hz as f32 }, &[], estimator_slot)
}

impl<'a, 'e> Replay<'a, 'e> {
    /// Replays into `app` (from [`app_for`]). Before the first frame the app is sent a PARAM_SET
    /// that rebuilds the estimator (to the same value), so the stack measurement covers it too.
    pub fn new(app: &'a mut App<'e>, fixture: &Fixture<'_>) -> Result<Self, ReplayError> {
        let sample_rate_hz = fixture.sample_rate_hz as f32;
        let set = rebuild_request(app.params());
        app.on_bytes(Instant::ZERO, Port::Telem, &set.0[..set.1]);
        let app_len = app.estimator().config().frame_len;
        if app_len != fixture.frame_len {
            return Err(ReplayError::FrameLen { fixture: fixture.frame_len, app: app_len });
        }
        Ok(Replay {
            app,
            frame_nanos: (fixture.frame_len as u64 * NANOS_PER_S)
                .checked_div(u64::from(fixture.sample_rate_hz))
                .unwrap_or(u64::MAX),
            sample_rate_hz,
            frame_len: fixture.frame_len,
            tx_bytes: 0,
        })
    }

    pub fn header(&self) -> Header {
        let c = self.app.estimator().config();
        Header {
            method: c.method.as_str(),
            extraction: c.extraction.as_str(),
            frame_len: c.frame_len,
            hop_len: c.hop_len,
            sample_rate_hz: self.sample_rate_hz,
            board_hop_len: Params::default().hop_len(TEENSY_SAMPLE_RATE_HZ),
        }
    }

    /// Feeds frame `frame` (its slots) and runs the app's periodic work at that frame's time.
    pub fn step(&mut self, frame: usize, wall_m: f32, slots: &[u32]) -> Line {
        // The end of the frame.
        let now = Instant::from_nanos(self.frame_nanos.saturating_mul(frame as u64 + 1));
        self.app.on_audio(now, slots);
        self.app.poll(now);
        for port in [Port::Telem, Port::Usb] {
            let q = self.app.tx_queue(port);
            self.tx_bytes += q.len();
            q.clear();
        }
        Line { frame, wall_m, estimate: self.app.last_estimate() }
    }

    /// MAVLink bytes the app produced so far (per port).
    pub fn tx_bytes(&self) -> usize {
        self.tx_bytes / 2
    }
}

/// A PARAM_SET of PSN_MAX_DIST to its current value, from a ground station (255, 190).
fn rebuild_request(params: &Params) -> ([u8; MAX_FRAME_LEN], usize) {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let msg = MavMessage::PARAM_SET(PARAM_SET_DATA {
        target_system: params.sysid(),
        target_component: params.compid(),
        param_id: table::param_id_bytes(table::MAX_DIST_M.name).into(),
        param_value: params.get(idx::MAX_DIST),
        param_type: table::MAX_DIST_M.kind.mav_param_type(),
    });
    let len =
        FrameWriter::new(GCS_SYSID, GCS_COMPID).write(&msg, &mut buf).map(|f| f.len()).unwrap_or(0);
    (buf, len)
}
