//! Fixed-bucket latency histogram: recording never allocates.

use serde::Serialize;

/// Sub-buckets per power of two: quantiles are exact to within 1/16 (6 %).
const SUB_BITS: u32 = 4;
const SUB: usize = 1 << SUB_BITS;
/// Values up to 2^40 ns (18 minutes) are bucketed; larger ones land in the last bucket.
const OCTAVES: usize = 40;
const BUCKETS: usize = (OCTAVES + 1) * SUB;

/// Log-linear histogram of nanosecond durations (HdrHistogram-style, fixed memory).
#[derive(Clone)]
pub struct Histogram {
    counts: Box<[u32; BUCKETS]>,
    total: u64,
    max_ns: u64,
    sum_ns: u128,
}

impl std::fmt::Debug for Histogram {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Histogram")
            .field("total", &self.total)
            .field("max_ns", &self.max_ns)
            .finish()
    }
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

/// Summary of a histogram in milliseconds, as reports show it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quantiles {
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
    pub mean_ms: f64,
}

fn bucket_of(ns: u64) -> usize {
    if ns < SUB as u64 {
        return ns as usize;
    }
    let octave = 63 - ns.leading_zeros(); // >= SUB_BITS
    let shift = octave - SUB_BITS;
    let sub = ((ns >> shift) as usize) & (SUB - 1);
    let index = (octave - SUB_BITS + 1) as usize * SUB + sub;
    index.min(BUCKETS - 1)
}

/// The largest value that falls in `bucket`: quantiles report upper bounds.
fn upper_of(bucket: usize) -> u64 {
    if bucket < SUB {
        return bucket as u64;
    }
    let octave = (bucket / SUB) as u32 - 1 + SUB_BITS;
    let sub = (bucket % SUB) as u64;
    let shift = octave - SUB_BITS;
    ((SUB as u64 + sub + 1) << shift) - 1
}

impl Histogram {
    pub fn new() -> Self {
        Self {
            counts: Box::new([0; BUCKETS]),
            total: 0,
            max_ns: 0,
            sum_ns: 0,
        }
    }

    pub fn record(&mut self, ns: u64) {
        let bucket = bucket_of(ns);
        self.counts[bucket] = self.counts[bucket].saturating_add(1);
        self.total += 1;
        self.max_ns = self.max_ns.max(ns);
        self.sum_ns += u128::from(ns);
    }

    pub fn count(&self) -> u64 {
        self.total
    }

    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// The value at quantile `q` in [0, 1] (bucket upper bound, capped by the true max).
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.total == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.total as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (bucket, &count) in self.counts.iter().enumerate() {
            seen += u64::from(count);
            if seen >= rank {
                return upper_of(bucket).min(self.max_ns);
            }
        }
        self.max_ns
    }

    pub fn quantiles(&self) -> Quantiles {
        let ms = |ns: u64| ns as f64 / 1e6;
        Quantiles {
            p50_ms: ms(self.quantile_ns(0.5)),
            p99_ms: ms(self.quantile_ns(0.99)),
            max_ms: ms(self.max_ns),
            mean_ms: if self.total == 0 {
                0.0
            } else {
                (self.sum_ns / u128::from(self.total)) as f64 / 1e6
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn small_values_are_exact() {
        let mut h = Histogram::new();
        for v in 0..10 {
            h.record(v);
        }
        assert_eq!(h.quantile_ns(0.5), 4);
        assert_eq!(h.quantile_ns(1.0), 9);
    }

    #[test]
    fn empty_histogram_reports_zero() {
        let h = Histogram::new();
        assert_eq!(h.quantiles().p99_ms, 0.0);
    }

    proptest! {
        #[test]
        fn a_value_lands_in_a_bucket_that_bounds_it(ns in 0u64..(1 << 40)) {
            let bucket = bucket_of(ns);
            prop_assert!(upper_of(bucket) >= ns);
            prop_assert!(bucket == 0 || upper_of(bucket - 1) < ns);
            // Relative error of the upper bound stays within one sub-bucket.
            prop_assert!((upper_of(bucket) - ns) as f64 <= (ns as f64 / SUB as f64).max(1.0));
        }

        #[test]
        fn quantiles_are_within_six_percent(values in prop::collection::vec(1u64..10_000_000, 1..200)) {
            let mut h = Histogram::new();
            for &v in &values { h.record(v); }
            let mut sorted = values.clone();
            sorted.sort_unstable();
            let rank = ((0.99 * sorted.len() as f64).ceil() as usize).max(1);
            let exact = sorted[rank - 1] as f64;
            let got = h.quantile_ns(0.99) as f64;
            prop_assert!(got >= exact && got <= exact * (1.0 + 1.0 / SUB as f64) + 1.0);
        }
    }
}
