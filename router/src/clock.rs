//! The tokio edge of the cores' time: one [`Epoch`] per task maps tokio's clock (real, or paused in
//! tests) onto [`propsonar_time::Instant`] and a core's `poll_timeout` back onto a tokio deadline.
//! The cores never see tokio's clock; nothing else in the router reads it for them.

use propsonar_time::Instant;

/// Tokio's instant at the cores' epoch.
#[derive(Debug, Clone, Copy)]
pub struct Epoch {
    start: tokio::time::Instant,
}

impl Epoch {
    /// An epoch at tokio's now.
    pub fn now() -> Self {
        Epoch { start: tokio::time::Instant::now() }
    }

    /// Tokio's now as core time.
    pub fn instant(&self) -> Instant {
        self.at(tokio::time::Instant::now())
    }

    /// A tokio instant (read once for a batch of datagrams) as core time.
    pub fn at(&self, now: tokio::time::Instant) -> Instant {
        Instant::ZERO + now.saturating_duration_since(self.start)
    }

    /// The tokio deadline of core time `at`; `None` if tokio cannot represent it ("never").
    pub fn to_tokio(&self, at: Instant) -> Option<tokio::time::Instant> {
        self.start.checked_add(at.since_epoch())
    }

    /// Sleeps until `deadline`, or forever for `None`.
    pub async fn sleep_until(deadline: Option<tokio::time::Instant>) {
        match deadline {
            Some(at) => tokio::time::sleep_until(at).await,
            None => std::future::pending().await,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use propsonar_time::Duration;

    #[tokio::test(start_paused = true)]
    async fn core_time_follows_tokio_time_from_the_epoch() {
        let epoch = Epoch::now();
        assert_eq!(epoch.instant(), Instant::ZERO);
        tokio::time::sleep(Duration::from_millis(1_500)).await;
        assert_eq!(epoch.instant(), Instant::from_millis(1_500));
        let due = epoch.to_tokio(Instant::from_millis(2_000)).expect("representable");
        Epoch::sleep_until(Some(due)).await;
        assert_eq!(epoch.instant(), Instant::from_millis(2_000));
    }
}
