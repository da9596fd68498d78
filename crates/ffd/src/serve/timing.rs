//! The RT loop's timing by the daemon's own monotonic clock: histograms of the feedback
//! period's error (between the receipts of consecutive frames) and of the latency from a
//! frame's receipt to its command's publish. The buckets are allocated once, before the loop;
//! recording a sample is an index and an add.

/// Width of one bucket, ns.
pub const BUCKET_NS: u64 = 1_000;
/// Buckets: 1 µs each up to 50 ms; a longer sample counts in the last one (its exact value
/// still reaches `max_ns`).
pub const BUCKETS: usize = 50_000;

/// Counts of samples per 1 µs bucket, with the exact largest sample.
#[derive(Clone, Debug)]
pub struct Histogram {
    counts: Box<[u64]>,
    count: u64,
    max_ns: u64,
    sum_ns: u128,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

impl Histogram {
    /// An empty histogram (the one allocation).
    pub fn new() -> Self {
        Self {
            counts: vec![0; BUCKETS].into_boxed_slice(),
            count: 0,
            max_ns: 0,
            sum_ns: 0,
        }
    }

    /// Forgets every sample (no allocation).
    pub fn clear(&mut self) {
        self.counts.fill(0);
        self.count = 0;
        self.max_ns = 0;
        self.sum_ns = 0;
    }

    /// Adds one sample.
    pub fn record(&mut self, ns: u64) {
        let b = ((ns / BUCKET_NS) as usize).min(BUCKETS - 1);
        self.counts[b] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
        self.sum_ns += u128::from(ns);
    }

    /// Adds every sample of `other`.
    pub fn merge(&mut self, other: &Histogram) {
        for (a, b) in self.counts.iter_mut().zip(other.counts.iter()) {
            *a += b;
        }
        self.count += other.count;
        self.max_ns = self.max_ns.max(other.max_ns);
        self.sum_ns += other.sum_ns;
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The largest sample, ns.
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// The mean, ns (0 without samples).
    pub fn mean_ns(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_ns as f64 / self.count as f64
        }
    }

    /// The `p`-quantile (0 < p ≤ 1): the upper edge of the bucket that holds it, never more
    /// than the largest sample; 0 without samples.
    pub fn percentile_ns(&self, p: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((p * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (b, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                if b == BUCKETS - 1 {
                    return self.max_ns; // the overflow bucket: only the largest is known
                }
                return ((b as u64 + 1) * BUCKET_NS).min(self.max_ns);
            }
        }
        self.max_ns
    }

    /// Samples of at least `ns` (to the bucket: a sample counts when its bucket starts at or
    /// above `ns` rounded down to a bucket edge).
    pub fn at_least(&self, ns: u64) -> u64 {
        let from = ((ns / BUCKET_NS) as usize).min(BUCKETS - 1);
        self.counts[from..].iter().sum()
    }

    /// Counts between consecutive `edges_ns` (and one bin past the last edge), for display.
    pub fn bins(&self, edges_ns: &[u64]) -> Vec<u64> {
        let mut out = vec![0; edges_ns.len() + 1];
        for (b, c) in self.counts.iter().enumerate() {
            if *c == 0 {
                continue;
            }
            let start = b as u64 * BUCKET_NS;
            let k = edges_ns.iter().take_while(|e| start >= **e).count();
            out[k] += c;
        }
        out
    }

    /// p50, p99, p99.9, max and the mean, µs, as JSON.
    pub fn summary_json(&self) -> serde_json::Value {
        let us = |ns: u64| ns as f64 * 1e-3;
        serde_json::json!({
            "samples": self.count,
            "p50_us": us(self.percentile_ns(0.5)),
            "p99_us": us(self.percentile_ns(0.99)),
            "p99_9_us": us(self.percentile_ns(0.999)),
            "max_us": us(self.max_ns),
            "mean_us": self.mean_ns() * 1e-3,
        })
    }
}

/// What the RT loop measured over a run.
#[derive(Clone, Debug, Default)]
pub struct LoopTiming {
    /// |period − nominal| between receipts of consecutive frames, ns (real-time buses).
    pub period_error: Histogram,
    /// Feedback received → command published, ns.
    pub latency: Histogram,
}

impl LoopTiming {
    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.period_error.clear();
        self.latency.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_against_a_sorted_list() {
        let mut h = Histogram::new();
        // 1000 samples: 0.5 µs .. 999.5 µs, and one far beyond the last bucket.
        let mut all: Vec<u64> = (0..1000).map(|k| k * 1000 + 500).collect();
        all.push(80_000_000);
        for &s in &all {
            h.record(s);
        }
        all.sort_unstable();
        for p in [0.5, 0.9, 0.99, 0.999, 1.0] {
            let exact = all[((p * all.len() as f64).ceil() as usize).max(1) - 1];
            let got = h.percentile_ns(p);
            // Within one bucket above the exact quantile, never below it, never above max.
            assert!(
                got >= exact && got <= exact + BUCKET_NS,
                "p{p}: {got} vs {exact}"
            );
        }
        assert_eq!(h.max_ns(), 80_000_000);
        assert_eq!(h.count(), 1001);
        assert_eq!(h.at_least(500_000), 501);
        assert_eq!(h.bins(&[100_000, 1_000_000]), vec![100, 900, 1]);
        assert_eq!(Histogram::new().percentile_ns(0.99), 0);
    }
}
