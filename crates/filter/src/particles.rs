//! The particle set: K hypotheses of the N-subgoal hidden state, each with its state at
//! the previous frame, which the constant-velocity motion needs.

use nalgebra::DMatrix;

use crate::subgoal_origin::SubgoalOrigin;

/// K x N particle states in `[0, 1]`, current and previous, stored as contiguous
/// column-major `f32` matrices: row k is particle k, column i is subgoal i, so each
/// subgoal's K values are one contiguous slice. That is the order in which motion,
/// likelihood and estimate walk them, and it lets those loops vectorise. `f32` halves
/// the memory traffic; a state in `[0, 1]` loses nothing that matters at 2^-24, and
/// every sum over particles is taken in `f64`.
#[derive(Debug, Clone)]
pub struct Particles {
    current: DMatrix<f32>,
    previous: DMatrix<f32>,
    // Scratch of the same shape, so that nothing allocates per frame: the motion noise
    // is drawn into it, and resampling gathers into it and rotates the three buffers.
    spare: DMatrix<f32>,
}

impl Particles {
    /// `k` particles all at `h0` (values clamped to `[0, 1]`), with zero velocity:
    /// the previous state equals the current one.
    pub fn new(k: usize, h0: &[f32]) -> Self {
        let n = h0.len();
        let current = DMatrix::from_fn(k, n, |_, i| h0[i].clamp(0.0, 1.0));
        Self {
            previous: current.clone(),
            spare: current.clone(),
            current,
        }
    }

    /// Number of particles K.
    pub fn len(&self) -> usize {
        self.current.nrows()
    }

    pub fn is_empty(&self) -> bool {
        self.current.nrows() == 0
    }

    /// Number of subgoals N.
    pub fn subgoals(&self) -> usize {
        self.current.ncols()
    }

    /// Current states, K x N.
    pub fn current(&self) -> &DMatrix<f32> {
        &self.current
    }

    /// States at the previous frame, K x N.
    pub fn previous(&self) -> &DMatrix<f32> {
        &self.previous
    }

    /// Subgoal `i`'s current value in every particle.
    pub fn current_column(&self, i: usize) -> &[f32] {
        column(&self.current, i)
    }

    /// Subgoal `i`'s current and previous values in every particle, to move them.
    #[cfg(test)]
    pub(crate) fn columns_mut(&mut self, i: usize) -> (&mut [f32], &mut [f32]) {
        (
            column_mut(&mut self.current, i),
            column_mut(&mut self.previous, i),
        )
    }

    /// Subgoal `i`'s current and previous values in every particle, and K values of
    /// scratch (for the motion noise) that the next resampling overwrites.
    pub(crate) fn columns_and_scratch_mut(
        &mut self,
        i: usize,
    ) -> (&mut [f32], &mut [f32], &mut [f32]) {
        (
            column_mut(&mut self.current, i),
            column_mut(&mut self.previous, i),
            column_mut(&mut self.spare, i),
        )
    }

    /// Replaces particle k by particle `indices[k]`, current and previous state
    /// together, so the velocity travels with the particle. `indices` must hold K
    /// indices below K.
    pub fn resample(&mut self, indices: &[usize]) {
        debug_assert_eq!(indices.len(), self.len());
        let k = self.len();
        if k == 0 {
            return;
        }
        // The gathered current states go to the spare buffer; the old current buffer,
        // no longer read, then takes the gathered previous states. Three buffers
        // rotate instead of four.
        gather(&self.current, indices, &mut self.spare);
        gather(&self.previous, indices, &mut self.current);
        std::mem::swap(&mut self.current, &mut self.spare);
        std::mem::swap(&mut self.previous, &mut self.spare);
    }

    /// Replaces subgoal `i`'s value in particle k by its value in particle
    /// `indices[k]`, current and previous together; the other subgoals keep theirs.
    /// This is resampling for a filter whose subgoals are independent: each column is
    /// resampled by its own weights.
    pub fn resample_column(&mut self, i: usize, indices: &[usize]) {
        debug_assert_eq!(indices.len(), self.len());
        let k = self.len();
        let scratch = &mut self.spare.as_mut_slice()[i * k..(i + 1) * k];
        for matrix in [&mut self.current, &mut self.previous] {
            let values = &mut matrix.as_mut_slice()[i * k..(i + 1) * k];
            for (&index, out) in indices.iter().zip(scratch.iter_mut()) {
                *out = values[index];
            }
            values.copy_from_slice(scratch);
        }
    }

    /// The particle set of a revised plan: column j copies column `i` for
    /// [`SubgoalOrigin::Keep`]`(i)`, or starts at the fresh status with zero velocity.
    /// `None` when a kept index is out of range.
    pub fn remap(&self, origins: &[SubgoalOrigin]) -> Option<Self> {
        let k = self.len();
        let n = origins.len();
        let mut current = DMatrix::zeros(k, n);
        let mut previous = DMatrix::zeros(k, n);
        for (j, origin) in origins.iter().enumerate() {
            match *origin {
                SubgoalOrigin::Keep(i) if i < self.subgoals() => {
                    column_mut(&mut current, j).copy_from_slice(column(&self.current, i));
                    column_mut(&mut previous, j).copy_from_slice(column(&self.previous, i));
                }
                SubgoalOrigin::Keep(_) => return None,
                SubgoalOrigin::Fresh(satisfied) => {
                    let value = if satisfied { 1.0 } else { 0.0 };
                    column_mut(&mut current, j).fill(value);
                    column_mut(&mut previous, j).fill(value);
                }
            }
        }
        Some(Self {
            spare: current.clone(),
            current,
            previous,
        })
    }
}

/// Two particle sets are equal when their states are; the resampling scratch is not
/// part of the state.
impl PartialEq for Particles {
    fn eq(&self, other: &Self) -> bool {
        self.current == other.current && self.previous == other.previous
    }
}

/// `to[k, i] = from[indices[k], i]` for every subgoal column i.
fn gather(from: &DMatrix<f32>, indices: &[usize], to: &mut DMatrix<f32>) {
    let k = from.nrows();
    let columns = from
        .as_slice()
        .chunks_exact(k)
        .zip(to.as_mut_slice().chunks_exact_mut(k));
    for (from, to) in columns {
        for (&index, value) in indices.iter().zip(to) {
            *value = from[index];
        }
    }
}

fn column(matrix: &DMatrix<f32>, i: usize) -> &[f32] {
    let k = matrix.nrows();
    &matrix.as_slice()[i * k..(i + 1) * k]
}

fn column_mut(matrix: &mut DMatrix<f32>, i: usize) -> &mut [f32] {
    let k = matrix.nrows();
    &mut matrix.as_mut_slice()[i * k..(i + 1) * k]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_every_particle_at_h0_with_zero_velocity() {
        let p = Particles::new(3, &[1.0, 0.0]);
        assert_eq!((p.len(), p.subgoals()), (3, 2));
        assert_eq!(p.current_column(0), &[1.0, 1.0, 1.0]);
        assert_eq!(p.current_column(1), &[0.0, 0.0, 0.0]);
        assert_eq!(p.current(), p.previous());
    }

    #[test]
    fn resampling_moves_current_and_previous_together() {
        let mut p = Particles::new(3, &[0.0, 0.0]);
        for k in 0..3 {
            for i in 0..2 {
                p.current[(k, i)] = (10 * k + i) as f32;
                p.previous[(k, i)] = (100 + 10 * k + i) as f32;
            }
        }
        p.resample(&[2, 2, 0]);
        assert_eq!(p.current_column(0), &[20.0, 20.0, 0.0]);
        assert_eq!(p.current_column(1), &[21.0, 21.0, 1.0]);
        assert_eq!(p.previous[(0, 1)], 121.0);
        assert_eq!(p.previous[(2, 0)], 100.0);
    }

    #[test]
    fn column_resampling_moves_one_subgoal_and_its_velocity() {
        let mut p = Particles::new(3, &[0.0, 0.0]);
        for k in 0..3 {
            for i in 0..2 {
                p.current[(k, i)] = (10 * k + i) as f32;
                p.previous[(k, i)] = (100 + 10 * k + i) as f32;
            }
        }
        p.resample_column(1, &[2, 0, 0]);
        assert_eq!(p.current_column(1), &[21.0, 1.0, 1.0]);
        assert_eq!(p.previous[(0, 1)], 121.0);
        assert_eq!(p.current_column(0), &[0.0, 10.0, 20.0]);
        assert_eq!(p.previous[(2, 0)], 120.0);
    }

    #[test]
    fn remap_keeps_columns_and_starts_fresh_ones_at_their_status() {
        let mut p = Particles::new(2, &[0.0, 0.0]);
        p.current[(0, 1)] = 0.75;
        p.previous[(0, 1)] = 0.5;
        let q = p
            .remap(&[SubgoalOrigin::Fresh(true), SubgoalOrigin::Keep(1)])
            .unwrap();
        assert_eq!(q.current_column(0), &[1.0, 1.0]);
        assert_eq!(q.previous[(1, 0)], 1.0);
        assert_eq!(q.current_column(1), &[0.75, 0.0]);
        assert_eq!(q.previous[(0, 1)], 0.5);
        assert!(p.remap(&[SubgoalOrigin::Keep(2)]).is_none());
    }
}
