//! The time of propsonar's sans-IO cores (estimator driver, router, controller, autopilot session,
//! mission runner, mock autopilots): one [`Instant`] newtype of integer nanoseconds since an epoch
//! the driver picks (boot, the start of a run, zero of a virtual clock), and [`core::time::Duration`]
//! for spans. Cores never read a clock: the driver passes `now` in, and asks `poll_timeout()` when
//! it must call them next, in the manner of quinn-proto and smoltcp.
//!
//! Integer nanoseconds keep virtual time exact (a 5 ms step is 5 ms after a million steps) and
//! span 584 years. Conversions to and from `f64` seconds exist for the control laws' arithmetic and
//! for reports; they are the only lossy ones.
//!
//! no_std, no alloc: the firmware uses it as well.
#![no_std]

use core::fmt;
use core::ops::{Add, AddAssign, Sub, SubAssign};

pub use core::time::Duration;

/// A point in time: nanoseconds since the driver's epoch. Ordered, hashable, `Copy`.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Instant {
    nanos: u64,
}

impl Instant {
    /// The epoch itself.
    pub const ZERO: Instant = Instant { nanos: 0 };
    /// The last representable instant (about 584 years after the epoch): "never" for timers.
    pub const MAX: Instant = Instant { nanos: u64::MAX };

    /// `nanos` nanoseconds after the epoch.
    pub const fn from_nanos(nanos: u64) -> Self {
        Instant { nanos }
    }

    /// `micros` microseconds after the epoch (saturating at [`Instant::MAX`]).
    pub const fn from_micros(micros: u64) -> Self {
        Instant { nanos: micros.saturating_mul(1_000) }
    }

    /// `millis` milliseconds after the epoch (saturating at [`Instant::MAX`]): the firmware's and
    /// MAVLink's `time_boot_ms` clock.
    pub const fn from_millis(millis: u64) -> Self {
        Instant { nanos: millis.saturating_mul(1_000_000) }
    }

    /// `secs` seconds after the epoch, rounded to the nearest nanosecond. Negative and NaN give
    /// the epoch; values past [`Instant::MAX`] saturate (an `as` cast, which never panics).
    pub fn from_secs_f64(secs: f64) -> Self {
        let nanos = secs * 1e9;
        // `as` saturates and maps NaN to 0; adding 0.5 rounds half up for positive values.
        Instant { nanos: (nanos + 0.5) as u64 }
    }

    /// The first instant whose [`Instant::as_secs_f64`] is `>= secs`: the due time of a timer a
    /// core keeps in `f64` seconds and compares with `now.as_secs_f64() >= due_s` (rounding to the
    /// nearest nanosecond could give an instant at which that test is still false).
    pub fn at_or_after_secs_f64(secs: f64) -> Self {
        let t = Instant::from_secs_f64(secs);
        if t.as_secs_f64() < secs && t != Instant::MAX {
            Instant { nanos: t.nanos + 1 }
        } else {
            t
        }
    }

    /// Nanoseconds since the epoch.
    pub const fn as_nanos(self) -> u64 {
        self.nanos
    }

    /// Whole milliseconds since the epoch, truncated to `u32` the way MAVLink's `time_boot_ms`
    /// wraps (after 49.7 days).
    pub const fn time_boot_ms(self) -> u32 {
        (self.nanos / 1_000_000) as u32
    }

    /// Seconds since the epoch as `f64` (exact to the nanosecond for 104 days).
    pub fn as_secs_f64(self) -> f64 {
        self.nanos as f64 / 1e9
    }

    /// The time since the epoch.
    pub const fn since_epoch(self) -> Duration {
        Duration::from_nanos(self.nanos)
    }

    /// `self - earlier`, or zero when `earlier` is later.
    pub const fn saturating_duration_since(self, earlier: Instant) -> Duration {
        Duration::from_nanos(self.nanos.saturating_sub(earlier.nanos))
    }

    /// `self - earlier`, or `None` when `earlier` is later.
    pub const fn checked_duration_since(self, earlier: Instant) -> Option<Duration> {
        match self.nanos.checked_sub(earlier.nanos) {
            Some(n) => Some(Duration::from_nanos(n)),
            None => None,
        }
    }

    /// `self + d`, or `None` past [`Instant::MAX`].
    pub fn checked_add(self, d: Duration) -> Option<Instant> {
        let d = u64::try_from(d.as_nanos()).ok()?;
        Some(Instant { nanos: self.nanos.checked_add(d)? })
    }

    /// `self + d`, saturating at [`Instant::MAX`].
    pub fn saturating_add(self, d: Duration) -> Instant {
        self.checked_add(d).unwrap_or(Instant::MAX)
    }

    /// `self - d`, saturating at the epoch.
    pub fn saturating_sub(self, d: Duration) -> Instant {
        let d = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        Instant { nanos: self.nanos.saturating_sub(d) }
    }
}

/// `Instant + Duration` and `Instant - Duration`, and their assigning forms, saturate: time never
/// wraps in a core, and going back stops at the epoch.
macro_rules! saturating_op {
    ($op:ident::$f:ident, $assign:ident::$f_assign:ident, $saturating:ident) => {
        impl $op<Duration> for Instant {
            type Output = Instant;
            fn $f(self, d: Duration) -> Instant {
                self.$saturating(d)
            }
        }

        impl $assign<Duration> for Instant {
            fn $f_assign(&mut self, d: Duration) {
                *self = self.$saturating(d);
            }
        }
    };
}
saturating_op!(Add::add, AddAssign::add_assign, saturating_add);
saturating_op!(Sub::sub, SubAssign::sub_assign, saturating_sub);

/// Saturating: an earlier `self` gives zero (as `std::time::Instant` does since Rust 1.60).
impl Sub<Instant> for Instant {
    type Output = Duration;
    fn sub(self, earlier: Instant) -> Duration {
        self.saturating_duration_since(earlier)
    }
}

impl fmt::Debug for Instant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Instant({}.{:09} s)", self.nanos / 1_000_000_000, self.nanos % 1_000_000_000)
    }
}

impl fmt::Display for Instant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}.{:03} s", self.nanos / 1_000_000_000, (self.nanos / 1_000_000) % 1_000)
    }
}

/// A `Duration` of `secs` seconds, rounded to the nanosecond; negative and NaN give zero, values
/// too large saturate (never panics, unlike `Duration::from_secs_f64`).
pub fn duration_from_secs_f64(secs: f64) -> Duration {
    Instant::from_secs_f64(secs).since_epoch()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn virtual_steps_stay_exact() {
        let step = Duration::from_millis(5);
        let mut t = Instant::ZERO;
        for _ in 0..1_000_000 {
            t += step;
        }
        assert_eq!(t, Instant::from_millis(5_000_000));
        assert_eq!(t.as_secs_f64(), 5000.0);
    }

    #[test]
    fn arithmetic_saturates_instead_of_panicking() {
        assert_eq!(Instant::from_millis(1) - Instant::from_millis(2), Duration::ZERO);
        assert_eq!(Instant::MAX + Duration::from_secs(1), Instant::MAX);
        assert_eq!(Instant::ZERO - Duration::from_secs(1), Instant::ZERO);
        assert_eq!(Instant::ZERO + Duration::MAX, Instant::MAX);
        assert_eq!(Instant::from_millis(u64::MAX), Instant::MAX);
        assert_eq!(Instant::from_millis(3).checked_duration_since(Instant::from_millis(4)), None);
    }

    #[test]
    fn f64_conversions_round_and_clamp() {
        assert_eq!(Instant::from_secs_f64(1.5), Instant::from_millis(1_500));
        assert_eq!(Instant::from_secs_f64(0.1).as_nanos(), 100_000_000);
        assert_eq!(Instant::from_secs_f64(-3.0), Instant::ZERO);
        assert_eq!(Instant::from_secs_f64(f64::NAN), Instant::ZERO);
        assert_eq!(Instant::from_secs_f64(f64::INFINITY), Instant::MAX);
        assert_eq!(duration_from_secs_f64(0.05), Duration::from_millis(50));
        assert_eq!(duration_from_secs_f64(-1.0), Duration::ZERO);
        assert_eq!(duration_from_secs_f64(f64::NAN), Duration::ZERO);
    }

    #[test]
    fn at_or_after_passes_the_f64_test_it_stands_for() {
        for secs in [0.0, 0.1, 0.15 + 1.0, 1.0 / 3.0, 2.0 / 48_000.0 * 1_024.0, 1234.5678901234] {
            let t = Instant::at_or_after_secs_f64(secs);
            assert!(t.as_secs_f64() >= secs, "{secs}");
            assert!((t - Duration::from_nanos(1)).as_secs_f64() < secs || t == Instant::ZERO);
        }
        assert_eq!(Instant::at_or_after_secs_f64(f64::NEG_INFINITY), Instant::ZERO);
        assert_eq!(Instant::at_or_after_secs_f64(f64::INFINITY), Instant::MAX);
    }

    #[test]
    fn time_boot_ms_wraps_like_mavlink() {
        assert_eq!(Instant::from_millis(1_234).time_boot_ms(), 1_234);
        assert_eq!(Instant::from_millis(u64::from(u32::MAX) + 6).time_boot_ms(), 5);
    }
}
