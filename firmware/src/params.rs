//! The sensor's parameter values over propsonar-dialect's table (`params::ALL`: names, types,
//! ranges, defaults, shared with the companion) and how they map onto the estimator config, the
//! geometry and the MAVLink identity. Values are kept as plain f32 numbers; the wire encoding is
//! the dialect's (`ParamDef::encode_value` / `decode_set`).

use propsonar_dialect::params::{self as table, ParamDef, ALL};
use propsonar_dsp::{EstimatorConfig, Extraction, Geometry, Method, MAX_PROPELLERS};

pub const PARAM_COUNT: usize = ALL.len();

/// What a change takes effect on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Applies {
    /// Used from the next message on (orientation, limits in messages, streaming rates).
    Now,
    /// Rebuilds the estimator (distance limits, averaging, look directions, geometry).
    Estimator,
    /// Stored, used after the next reboot (the dialect's list: frame length, method, system and
    /// component id, baud; changing those under a live link would cut or confuse it).
    Reboot,
}

/// Why a PARAM_SET was refused (the PARAM_VALUE echo then carries the unchanged value).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamError {
    UnknownIndex,
    /// Outside [min, max], not finite, or not an integer for an INT32 parameter.
    Invalid,
    ReadOnly,
    /// Valid alone, but the estimator refuses the resulting config (e.g. a frame length that is
    /// not a power of two, or larger than the firmware's 2048).
    Rejected,
}

const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// Index of `def` in the dialect's table, at compile time.
const fn index(def: &ParamDef) -> usize {
    let mut i = 0;
    while i < ALL.len() {
        if same(ALL[i].name, def.name) {
            return i;
        }
        i += 1;
    }
    panic!("parameter not in propsonar_dialect::params::ALL")
}

/// Index of each parameter in the table (= PARAM_VALUE.param_index).
pub mod idx {
    use super::{index, table};
    pub const METHOD: usize = index(&table::METHOD);
    pub const EXTRACT: usize = index(&table::EXTRACT);
    pub const FRAME_LEN: usize = index(&table::FRAME_LEN);
    pub const CSD_FRAMES: usize = index(&table::CSD_FRAMES);
    pub const LOOK_WALL: usize = index(&table::LOOK_WALL_DEG);
    pub const LOOK_PROP: usize = index(&table::LOOK_PROP_DEG);
    pub const RATE_HZ: usize = index(&table::RATE_HZ);
    pub const STATUS_RATE_HZ: usize = index(&table::STATUS_RATE_HZ);
    pub const ORIENT: usize = index(&table::ORIENT);
    pub const SENSOR_ID: usize = index(&table::SENSOR_ID);
    pub const MIN_DIST: usize = index(&table::MIN_DIST_M);
    pub const MAX_DIST: usize = index(&table::MAX_DIST_M);
    pub const SYSID: usize = index(&table::SYSID);
    pub const COMPID: usize = index(&table::COMPID);
    pub const BAUD: usize = index(&table::BAUD);
    pub const SOUND_SPEED: usize = index(&table::SOUND_SPEED);
    pub const MIC_X: usize = index(&table::MIC_X_M);
    pub const PROP_COUNT: usize = index(&table::PROP_COUNT);
    pub const DS_ENABLE: usize = index(&table::DS_ENABLE);
    pub const DS_RATE_HZ: usize = index(&table::DS_RATE_HZ);
    pub const DS_LEN: usize = index(&table::DS_LEN);
    pub const CAL_STATE: usize = index(&table::CAL_STATE);
    pub const CMD_SYSID: usize = index(&table::CMD_SYSID);
    /// PSN_PRP1_X; propeller n axis a is at PROP_FIRST + 3 (n - 1) + a.
    pub const PROP_FIRST: usize = index(&table::PROP_POSITIONS[0][0]);
}

/// PSN_CAL_STATE values (dialect docs).
pub mod cal_state {
    pub const NONE: f32 = 0.0;
    pub const RUNNING: f32 = 1.0;
    pub const DONE: f32 = 2.0;
    pub const FAILED: f32 = 3.0;
}

/// Current parameter values, in table order.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    values: [f32; PARAM_COUNT],
}

impl Default for Params {
    /// The table's defaults, except the geometry (sound speed, mic, propellers), which comes from
    /// propsonar-dsp's `Geometry::paper_vehicle()`: the estimator's own model of the vehicle.
    fn default() -> Self {
        let mut values = [0.0; PARAM_COUNT];
        for (v, d) in values.iter_mut().zip(ALL.iter()) {
            *v = d.default;
        }
        let g = Geometry::paper_vehicle();
        values[idx::SOUND_SPEED] = g.sound_speed_m_s;
        values[idx::MIC_X] = g.mics[0][0];
        values[idx::PROP_COUNT] = g.propellers.len() as f32;
        for slot in 0..MAX_PROPELLERS {
            let p = g.propellers.get(slot).copied().unwrap_or([0.0; 3]);
            for (axis, &c) in p.iter().enumerate() {
                values[idx::PROP_FIRST + 3 * slot + axis] = c;
            }
        }
        Params { values }
    }
}

impl Params {
    pub fn get(&self, index: usize) -> f32 {
        self.values.get(index).copied().unwrap_or(0.0)
    }

    pub fn def(index: usize) -> Option<&'static ParamDef> {
        ALL.get(index)
    }

    pub fn index_of(name: &str) -> Option<usize> {
        ALL.iter().position(|d| d.name == name)
    }

    /// What a change of parameter `index` takes effect on.
    pub fn applies(index: usize) -> Applies {
        match index {
            idx::FRAME_LEN | idx::METHOD | idx::SYSID | idx::COMPID | idx::BAUD => Applies::Reboot,
            idx::EXTRACT
            | idx::CSD_FRAMES
            | idx::LOOK_WALL
            | idx::LOOK_PROP
            | idx::MIN_DIST
            | idx::MAX_DIST
            | idx::SOUND_SPEED
            | idx::MIC_X
            | idx::PROP_COUNT => Applies::Estimator,
            i if i >= idx::PROP_FIRST => Applies::Estimator,
            // The rate sets the hop, i.e. the frames the estimator gets.
            idx::RATE_HZ => Applies::Estimator,
            _ => Applies::Now,
        }
    }

    /// Sets a value from a PARAM_SET (already decoded from the wire); the caller rebuilds what
    /// [`Params::applies`] says.
    pub fn set(&mut self, index: usize, value: f32) -> Result<Applies, ParamError> {
        let d = ALL.get(index).ok_or(ParamError::UnknownIndex)?;
        if d.read_only {
            return Err(ParamError::ReadOnly);
        }
        self.set_internal(index, value)?;
        Ok(Self::applies(index))
    }

    /// Sets a value without the read-only check (the firmware's own state, e.g. PSN_CAL_STATE).
    pub fn set_internal(&mut self, index: usize, value: f32) -> Result<(), ParamError> {
        let d = ALL.get(index).ok_or(ParamError::UnknownIndex)?;
        if !d.accepts(value) {
            return Err(ParamError::Invalid);
        }
        self.values[index] = value;
        Ok(())
    }

    /// Loads stored (name, value) pairs; unknown names and invalid values are skipped.
    pub fn load<'a>(&mut self, stored: impl Iterator<Item = (&'a str, f32)>) -> usize {
        let mut loaded = 0;
        for (name, value) in stored {
            if let Some(i) = Self::index_of(name) {
                if self.set_internal(i, value).is_ok() {
                    loaded += 1;
                }
            }
        }
        loaded
    }

    /// (name, value) of every parameter, for storage.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, f32)> + '_ {
        ALL.iter().zip(self.values.iter()).map(|(d, &v)| (d.name, v))
    }

    fn int(&self, index: usize) -> u32 {
        self.values[index] as u32
    }

    pub fn sysid(&self) -> u8 {
        self.int(idx::SYSID) as u8
    }

    /// Whether a sender of system `system_id` may change parameters, reboot or calibrate: the
    /// vehicle's own system (autopilot, companion) and PSN_CMD_SYSID (default 255, the GCS).
    pub fn command_allowed_from(&self, system_id: u8) -> bool {
        let extra = self.get(idx::CMD_SYSID) as u8;
        system_id == self.sysid() || (extra != 0 && system_id == extra)
    }

    pub fn compid(&self) -> u8 {
        self.int(idx::COMPID) as u8
    }

    pub fn baud(&self) -> u32 {
        self.int(idx::BAUD)
    }

    pub fn frame_len(&self) -> usize {
        self.int(idx::FRAME_LEN) as usize
    }

    /// Samples between estimates: at least `PSN_RATE_HZ` estimates per second, without overlap
    /// when one frame per period is enough (the estimator refuses hop > frame).
    pub fn hop_len(&self, sample_rate_hz: f32) -> usize {
        self.hop_len_for(sample_rate_hz, self.frame_len())
    }

    /// [`Params::hop_len`] for a given frame length (the one running, before a reboot applies
    /// a changed PSN_FRAME_LEN).
    pub fn hop_len_for(&self, sample_rate_hz: f32, frame_len: usize) -> usize {
        let per_rate = (sample_rate_hz / self.values[idx::RATE_HZ]) as usize;
        per_rate.clamp(1, frame_len.max(1))
    }

    pub fn method(&self) -> Method {
        if self.int(idx::METHOD) == 1 {
            Method::Channel
        } else {
            Method::Beam
        }
    }

    /// Delay series stream rate (0 = off).
    pub fn series_rate_hz(&self) -> f32 {
        if self.int(idx::DS_ENABLE) == 0 {
            0.0
        } else {
            self.values[idx::DS_RATE_HZ]
        }
    }

    pub fn status_rate_hz(&self) -> f32 {
        self.values[idx::STATUS_RATE_HZ]
    }

    pub fn geometry(&self) -> Geometry {
        let mut g = Geometry::paper_vehicle();
        g.sound_speed_m_s = self.values[idx::SOUND_SPEED];
        let x = self.values[idx::MIC_X];
        g.mics = [[x, 0.0, 0.0], [-x, 0.0, 0.0]];
        g.propellers.clear();
        let count = (self.int(idx::PROP_COUNT) as usize).min(MAX_PROPELLERS);
        for n in 0..count {
            let at = idx::PROP_FIRST + 3 * n;
            // count <= MAX_PROPELLERS: cannot fail.
            let _ = g.propellers.push([self.values[at], self.values[at + 1], self.values[at + 2]]);
        }
        g
    }

    /// The estimator config at boot: everything from the parameters.
    pub fn estimator_config(&self, sample_rate_hz: f32) -> EstimatorConfig {
        self.estimator_config_with(sample_rate_hz, self.frame_len(), self.method())
    }

    /// The config with frame length and method pinned (to the running ones: those two change
    /// only at reboot).
    pub fn estimator_config_with(
        &self,
        sample_rate_hz: f32,
        frame_len: usize,
        method: Method,
    ) -> EstimatorConfig {
        let mut c = EstimatorConfig::with_frame(sample_rate_hz, frame_len);
        c.hop_len = self.hop_len_for(sample_rate_hz, frame_len);
        c.method = method;
        c.extraction =
            if self.int(idx::EXTRACT) == 0 { Extraction::Paper } else { Extraction::Tracked };
        c.csd_frames = self.int(idx::CSD_FRAMES) as usize;
        c.min_distance_m = self.values[idx::MIN_DIST];
        c.max_distance_m = self.values[idx::MAX_DIST];
        c.wall_direction = azimuth(self.values[idx::LOOK_WALL]);
        c.propeller_direction = azimuth(self.values[idx::LOOK_PROP]);
        c
    }
}

/// Unit vector in the body frame's horizontal plane, `deg` from the array axis (x, forward)
/// towards y (right).
pub fn azimuth(deg: f32) -> [f32; 3] {
    let rad = deg.to_radians();
    // sin(180 deg) in f32 is -8.7e-8, not 0: snap tiny components so the default look
    // directions are exactly the estimator's defaults.
    let snap = |v: f32| if v.abs() < 1e-6 { 0.0 } else { v };
    [snap(libm::cosf(rad)), snap(libm::sinf(rad)), 0.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_match_the_table() {
        assert_eq!(ALL[idx::METHOD].name, "PSN_METHOD");
        assert_eq!(ALL[idx::PROP_FIRST].name, "PSN_PRP1_X");
        assert_eq!(ALL[idx::PROP_FIRST + 3 * 7 + 2].name, "PSN_PRP8_Z");
        let p = Params::default();
        assert_eq!(p.sysid(), 1);
        assert_eq!(p.compid(), 158);
        assert_eq!(p.baud(), 115_200);
        for (i, d) in ALL.iter().enumerate() {
            assert!(d.accepts(p.get(i)), "default of {} not accepted by its own range", d.name);
        }
    }

    #[test]
    fn defaults_reproduce_the_dsp_geometry_and_config() {
        let p = Params::default();
        assert_eq!(p.geometry(), Geometry::paper_vehicle());
        let c = p.estimator_config(44_100.0);
        let d = EstimatorConfig::default();
        assert_eq!(
            (c.frame_len, c.hop_len, c.method, c.extraction),
            (2048, 2048, Method::Beam, Extraction::Tracked)
        );
        assert_eq!(
            (c.wall_direction, c.propeller_direction),
            (d.wall_direction, d.propeller_direction)
        );
        assert_eq!(c.csd_frames, d.csd_frames);
        assert!(c.validate().is_ok());
    }

    #[test]
    fn rate_sets_the_hop() {
        let mut p = Params::default();
        assert_eq!(p.hop_len(44_100.0), 2048); // 21.5 Hz >= 20 Hz without overlap
        assert_eq!(p.set(idx::RATE_HZ, 40.0), Ok(Applies::Estimator));
        assert_eq!(p.hop_len(44_100.0), 1102);
        p.set(idx::FRAME_LEN, 512.0).expect("in range");
        assert_eq!(p.hop_len(44_100.0), 512);
    }

    #[test]
    fn bad_values_are_refused() {
        let mut p = Params::default();
        assert_eq!(p.set(idx::METHOD, 2.0), Err(ParamError::Invalid));
        assert_eq!(p.set(idx::METHOD, 0.5), Err(ParamError::Invalid));
        assert_eq!(p.set(idx::MAX_DIST, f32::NAN), Err(ParamError::Invalid));
        assert_eq!(p.set(idx::CAL_STATE, 2.0), Err(ParamError::ReadOnly));
        assert_eq!(p.set(PARAM_COUNT, 1.0), Err(ParamError::UnknownIndex));
        assert_eq!(p, Params::default());
        assert_eq!(p.set(idx::BAUD, 921_600.0), Ok(Applies::Reboot));
        assert_eq!(p.baud(), 921_600);
        let loaded =
            p.load([("PSN_SYSID", 7.0f32), ("NOT_A_PARAM", 1.0), ("PSN_METHOD", 9.0)].into_iter());
        assert_eq!(loaded, 1);
        assert_eq!(p.sysid(), 7);
    }
}
