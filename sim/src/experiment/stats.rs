//! The statistics the tables stand on: a mean with its 95 % confidence interval, and a
//! paired comparison of two planners on the same seeds and start points.

use statrs::distribution::{Binomial, ContinuousCDF, DiscreteCDF, StudentsT};

/// A mean and the half-width of its two-sided 95 % interval (Student's t on n - 1 degrees of
/// freedom: the tables have 10-20 runs a cell, too few for the normal's 1.96).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeanCi {
    pub mean: f64,
    /// `None` for fewer than two values.
    pub half_width: Option<f64>,
}

pub fn mean_ci95(values: &[f64]) -> Option<MeanCi> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return Some(MeanCi {
            mean,
            half_width: None,
        });
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Some(MeanCi {
        mean,
        half_width: t975(n - 1.0).map(|t| t * (var / n).sqrt()),
    })
}

/// The 97.5 % quantile of Student's t.
fn t975(degrees_of_freedom: f64) -> Option<f64> {
    StudentsT::new(0.0, 1.0, degrees_of_freedom)
        .ok()
        .map(|t| t.inverse_cdf(0.975))
}

/// `a` against `b` over pairs run on the same mission, seed and start point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Paired {
    pub pairs: usize,
    /// Pairs where `a` scored higher, lower, the same.
    pub wins: usize,
    pub losses: usize,
    pub ties: usize,
    /// Mean of a - b, with its 95 % interval (paired t).
    pub difference: MeanCi,
    /// Two-sided exact sign test over the untied pairs (1.0 when all tie).
    pub p_sign: f64,
}

pub fn paired(pairs: &[(f64, f64)]) -> Option<Paired> {
    let differences: Vec<f64> = pairs.iter().map(|(a, b)| a - b).collect();
    let difference = mean_ci95(&differences)?;
    // Scores are sums of path lengths: below this they are the same run's arithmetic.
    const TIE: f64 = 1e-9;
    let wins = differences.iter().filter(|d| **d > TIE).count();
    let losses = differences.iter().filter(|d| **d < -TIE).count();
    Some(Paired {
        pairs: pairs.len(),
        wins,
        losses,
        ties: pairs.len() - wins - losses,
        difference,
        p_sign: sign_test_p(wins, losses),
    })
}

/// P(a split at least as uneven as `wins`:`losses` | each side equally likely), two-sided.
fn sign_test_p(wins: usize, losses: usize) -> f64 {
    let n = (wins + losses) as u64;
    if n == 0 {
        return 1.0;
    }
    let Ok(binomial) = Binomial::new(0.5, n) else {
        return 1.0;
    };
    let fewer = wins.min(losses) as u64;
    (2.0 * binomial.cdf(fewer)).min(1.0)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_interval_uses_students_t() {
        // n = 10, sd = 1: t(0.975, 9) = 2.262, so the half-width is 2.262 / sqrt(10).
        let values: Vec<f64> = (0..10)
            .map(|i| if i % 2 == 0 { -1.0 } else { 1.0 })
            .collect();
        let ci = mean_ci95(&values).unwrap();
        let sd = (10.0f64 / 9.0).sqrt();
        assert!(ci.mean.abs() < 1e-12);
        assert!((ci.half_width.unwrap() - 2.2622 * sd / 10f64.sqrt()).abs() < 1e-3);
        assert_eq!(mean_ci95(&[0.4]).unwrap().half_width, None);
        assert_eq!(mean_ci95(&[]), None);
    }

    #[test]
    fn the_sign_test_is_exact() {
        // 10 wins, no loss: 2 / 2^10.
        assert!((sign_test_p(10, 0) - 2.0 / 1024.0).abs() < 1e-12);
        // 8:2 -> 2 * (1 + 10 + 45) / 1024.
        assert!((sign_test_p(8, 2) - 112.0 / 1024.0).abs() < 1e-12);
        assert_eq!(sign_test_p(5, 5), 1.0);
        assert_eq!(sign_test_p(0, 0), 1.0);
    }

    #[test]
    fn pairs_count_wins_losses_and_ties() {
        let p = paired(&[(0.5, 0.3), (0.2, 0.4), (0.7, 0.7), (0.9, 0.1)]).unwrap();
        assert_eq!((p.pairs, p.wins, p.losses, p.ties), (4, 2, 1, 1));
        assert!((p.difference.mean - 0.2).abs() < 1e-12);
    }
}
