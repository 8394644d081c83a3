//! The paper's law: one position correction x_c = Kp (x_t - x_p) per accepted estimate, from
//! where the vehicle was when the estimate was taken. Holds its command between estimates.

/// The latest command and whether an estimate arrived since it was computed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PaperLaw {
    kp: f64,
    command_m: Option<f64>,
    fresh: bool,
}

impl PaperLaw {
    pub(crate) fn new(kp: f64) -> Self {
        PaperLaw { kp, command_m: None, fresh: false }
    }

    /// An estimate was accepted: the next poll computes a new command.
    pub(crate) fn estimate_arrived(&mut self) {
        self.fresh = true;
    }

    /// Whether a new command is due; consumes the estimate.
    pub(crate) fn take_fresh(&mut self) -> bool {
        std::mem::take(&mut self.fresh)
    }

    /// A new command from an estimate of `measured_m` taken at forward coordinate `base_m`:
    /// positive corrections move away from the wall.
    pub(crate) fn correct(&mut self, target_m: f64, measured_m: f64, base_m: f64) {
        let correction_m = self.kp * (target_m - measured_m);
        self.command_m = Some(base_m - correction_m);
    }

    /// The command in force (m), if any since the last reset.
    pub(crate) fn command_m(&self) -> Option<f64> {
        self.command_m
    }

    /// Forgets the command (a start, the end of a hold).
    pub(crate) fn reset(&mut self) {
        self.command_m = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_correction_per_estimate_held_until_reset() {
        let mut law = PaperLaw::new(0.5);
        assert!(!law.take_fresh());
        law.estimate_arrived();
        assert!(law.take_fresh());
        assert!(!law.take_fresh(), "consumed");
        // 0.2 m measured, 0.12 m wanted: Kp * 0.08 towards the wall from where it was measured
        law.correct(0.12, 0.2, 1.0);
        assert!((law.command_m().expect("command") - 1.04).abs() < 1e-12);
        law.correct(0.3, 0.2, 1.0);
        assert!((law.command_m().expect("command") - 0.95).abs() < 1e-12, "too close: back off");
        law.reset();
        assert_eq!(law.command_m(), None);
    }
}
