//! A sparse Cholesky solve for factrs's Levenberg-Marquardt that reports a failed
//! factorisation instead of panicking.
//!
//! factrs's own `CholeskySolver` calls `expect` on the factorisation, so a system that is not
//! positive definite (a gauge freedom that damping cannot fix, entries that overflowed to
//! infinity) panics; the release build aborts on panic, which would take the whole flight
//! process down with it. This solver returns a zero step instead, which LM rejects like any
//! step that does not lower the cost, and records why, so the pose graph turns it into an
//! error after the solve and the caller keeps flying on the poses it had.

use std::cell::RefCell;
use std::rc::Rc;

use factrs::dtype;
use factrs::linear::LinearSolver;
use faer::linalg::solvers::Solve;
use faer::sparse::SparseColMatRef;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::{Mat, MatRef, Side};

/// Cholesky through faer, or a zero step and a recorded reason.
#[derive(Debug, Clone, Default)]
pub(super) struct GuardedCholesky {
    symbolic: Option<SymbolicLlt<usize>>,
    /// Why the latest factorisation failed, `None` once one succeeds; shared with the
    /// caller, which keeps a clone.
    pub failure: Rc<RefCell<Option<String>>>,
}

impl GuardedCholesky {
    fn factor(&mut self, a: SparseColMatRef<usize, dtype>) -> Result<Llt<usize, dtype>, String> {
        if a.nrows() != a.ncols() {
            return Err(format!("system is {}x{}, not square", a.nrows(), a.ncols()));
        }
        let symbolic = match &self.symbolic {
            Some(symbolic) => symbolic.clone(),
            None => {
                let symbolic = SymbolicLlt::try_new(a.symbolic(), Side::Lower)
                    .map_err(|e| format!("symbolic Cholesky failed: {e:?}"))?;
                self.symbolic = Some(symbolic.clone());
                symbolic
            }
        };
        Llt::try_new_with_symbolic(symbolic, a, Side::Lower)
            .map_err(|e| format!("the normal equations are not positive definite ({e:?})"))
    }
}

impl LinearSolver for GuardedCholesky {
    fn solve_symmetric(
        &mut self,
        a: SparseColMatRef<usize, dtype>,
        b: MatRef<dtype>,
    ) -> Mat<dtype> {
        match self.factor(a) {
            Ok(llt) => {
                // LM raises its damping after a failed step: only a failure it could not
                // damp away, the last attempt, is the solve's failure.
                *self.failure.borrow_mut() = None;
                llt.solve(b)
            }
            Err(why) => {
                *self.failure.borrow_mut() = Some(why);
                Mat::zeros(b.nrows(), b.ncols())
            }
        }
    }

    fn solve_lst_sq(&mut self, a: SparseColMatRef<usize, dtype>, b: MatRef<dtype>) -> Mat<dtype> {
        let Ok(at) = a.transpose().to_col_major() else {
            *self.failure.borrow_mut() = Some("cannot transpose the Jacobian".to_owned());
            return Mat::zeros(a.ncols(), b.ncols());
        };
        let ata = at.as_ref() * a;
        let atb = at.as_ref() * b;
        self.solve_symmetric(ata.as_ref(), atb.as_ref())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use faer::sparse::{SparseColMat, Triplet};

    use super::*;

    fn matrix(n: usize, diagonal: &[f64]) -> SparseColMat<usize, f64> {
        let triplets: Vec<Triplet<usize, usize, f64>> = diagonal
            .iter()
            .enumerate()
            .map(|(i, &v)| Triplet::new(i, i, v))
            .collect();
        SparseColMat::try_new_from_triplets(n, n, &triplets).unwrap()
    }

    #[test]
    fn a_positive_definite_system_is_solved() {
        let mut solver = GuardedCholesky::default();
        let a = matrix(2, &[2.0, 4.0]);
        let b = Mat::from_fn(2, 1, |i, _| [2.0, 8.0][i]);
        let x = solver.solve_symmetric(a.as_ref(), b.as_ref());
        assert!((x[(0, 0)] - 1.0).abs() < 1e-12 && (x[(1, 0)] - 2.0).abs() < 1e-12);
        assert!(solver.failure.borrow().is_none());
    }

    #[test]
    fn a_singular_indefinite_or_nan_system_gives_a_zero_step_and_a_reason() {
        for diagonal in [[1.0, 0.0], [1.0, f64::NAN], [1.0, -1.0]] {
            let mut solver = GuardedCholesky::default();
            let a = matrix(2, &diagonal);
            let b = Mat::from_fn(2, 1, |_, _| 1.0);
            let x = solver.solve_symmetric(a.as_ref(), b.as_ref());
            assert_eq!((x[(0, 0)], x[(1, 0)]), (0.0, 0.0), "{diagonal:?}");
            let why = solver.failure.borrow().clone();
            assert!(
                why.is_some_and(|w| w.contains("not positive definite")),
                "{diagonal:?}"
            );
        }
    }
}
