//! The step timeout of a transfer, set from the round trip measured on the link the
//! way TCP sets its retransmission timeout (RFC 6298).
//!
//! A fixed timeout is wrong on every link but one: on loopback a lost exchange would
//! wait 1.5 s where 20 ms is plenty, and on a slow, busy radio 1.5 s may be too short.
//! So each answered exchange (a request answered by the item, an item answered by the
//! next request) is a round-trip sample:
//!
//! * the first sample R sets SRTT = R and RTTVAR = R/2;
//! * each later one sets RTTVAR = 3/4 RTTVAR + 1/4 |SRTT - R|, then SRTT = 7/8 SRTT + 1/8 R;
//! * the timeout is SRTT + max(granularity, 4 RTTVAR), kept within `[min, max]`.
//!
//! Until the first sample the timeout is the configured initial one. Each timeout
//! doubles it (up to `max`) until an exchange is answered again, so a link that has
//! become slower is not flooded. Exchanges that were resent give no sample (Karn's
//! rule: the answer may belong to either copy).

use std::time::Duration;

/// Clock granularity term of RFC 6298 (G): the smallest variance allowed for.
const GRANULARITY: Duration = Duration::from_millis(1);

/// Round-trip estimator and the timeout it gives. Pure arithmetic, no clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RtoEstimator {
    min: Duration,
    max: Duration,
    /// Smoothed round trip and its variation; None before the first sample.
    srtt: Option<Duration>,
    rttvar: Duration,
    /// The timeout before backoff.
    base: Duration,
    /// Timeouts since the last answered exchange (each doubles the timeout).
    backoffs: u32,
}

impl RtoEstimator {
    /// `initial` until the first sample; every timeout is kept within `[min, max]`.
    pub fn new(initial: Duration, min: Duration, max: Duration) -> Self {
        let max = max.max(min);
        RtoEstimator {
            min,
            max,
            srtt: None,
            rttvar: Duration::ZERO,
            base: initial.clamp(min, max),
            backoffs: 0,
        }
    }

    /// An exchange that was sent once was answered after `rtt`.
    pub fn sample(&mut self, rtt: Duration) {
        match self.srtt {
            None => {
                self.srtt = Some(rtt);
                self.rttvar = rtt / 2;
            }
            Some(srtt) => {
                let err = srtt.abs_diff(rtt);
                self.rttvar = (self.rttvar * 3 + err) / 4;
                self.srtt = Some((srtt * 7 + rtt) / 8);
            }
        }
        let srtt = self.srtt.unwrap_or(rtt);
        self.base = (srtt + (self.rttvar * 4).max(GRANULARITY)).clamp(self.min, self.max);
        self.backoffs = 0;
    }

    /// An exchange was answered (perhaps after resends): the backoff ends, the
    /// estimate stays.
    pub fn answered(&mut self) {
        self.backoffs = 0;
    }

    /// The step timed out: the next wait is twice as long (up to the maximum).
    pub fn backoff(&mut self) {
        self.backoffs = self.backoffs.saturating_add(1);
    }

    /// How long to wait for the answer to what is sent now.
    pub fn timeout(&self) -> Duration {
        let factor = 1u32 << self.backoffs.min(16);
        self.base.saturating_mul(factor).min(self.max)
    }

    /// The smoothed round trip, once one was measured.
    pub fn srtt(&self) -> Option<Duration> {
        self.srtt
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn the_first_sample_sets_srtt_and_half_of_it_as_variation() {
        let mut r = RtoEstimator::new(ms(1500), ms(20), ms(5000));
        assert_eq!(r.timeout(), ms(1500));
        r.sample(ms(40));
        // RFC 6298 2.2: SRTT = 40, RTTVAR = 20, RTO = 40 + 4 * 20 = 120.
        assert_eq!(r.srtt(), Some(ms(40)));
        assert_eq!(r.timeout(), ms(120));
    }

    #[test]
    fn later_samples_smooth_as_rfc_6298_says() {
        let mut r = RtoEstimator::new(ms(1500), ms(1), ms(5000));
        r.sample(ms(100));
        r.sample(ms(200));
        // RTTVAR = 3/4 * 50 + 1/4 * |100 - 200| = 62.5; SRTT = 7/8 * 100 + 1/8 * 200
        // = 112.5; RTO = 112.5 + 4 * 62.5 = 362.5 ms.
        assert_eq!(r.srtt(), Some(Duration::from_micros(112_500)));
        assert_eq!(r.timeout(), Duration::from_micros(362_500));
    }

    #[test]
    fn bounds_hold_and_timeouts_double_until_an_answer() {
        let mut r = RtoEstimator::new(ms(1500), ms(50), ms(2000));
        r.sample(ms(2));
        // 2 + 4 * 1 = 6 ms, below the minimum.
        assert_eq!(r.timeout(), ms(50));
        r.backoff();
        assert_eq!(r.timeout(), ms(100));
        r.backoff();
        r.backoff();
        assert_eq!(r.timeout(), ms(400));
        for _ in 0..40 {
            r.backoff();
        }
        assert_eq!(r.timeout(), ms(2000));
        r.answered();
        assert_eq!(r.timeout(), ms(50));
    }
}
