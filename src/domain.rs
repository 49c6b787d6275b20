//! The computational box: an axis-aligned region with optionally periodic axes.
//!
//! Every pair displacement in exisph goes through [`Domain::displacement`], so that
//! periodic axes (minimum-image convention) are handled in one place for the
//! neighbour search, its brute-force oracle and every SPH operator.

use nalgebra::SVector;
use thiserror::Error;

/// A point or vector in `D` dimensions [m].
pub type Vector<const D: usize> = SVector<f64, D>;

/// Why a domain could not be built.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum DomainError {
    /// `max` is not strictly greater than `min` along `axis`.
    #[error("domain axis {axis}: max ({max}) must be greater than min ({min})")]
    Empty { axis: usize, min: f64, max: f64 },
    /// A bound is NaN or infinite.
    #[error("domain axis {axis}: bounds must be finite, got min = {min}, max = {max}")]
    NotFinite { axis: usize, min: f64, max: f64 },
}

/// An axis-aligned box `[min, max)` [m]; axis `a` wraps around when `periodic[a]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Domain<const D: usize> {
    min: Vector<D>,
    max: Vector<D>,
    periodic: [bool; D],
}

impl<const D: usize> Domain<D> {
    /// A box from its lower and upper corners.
    pub fn new(min: Vector<D>, max: Vector<D>, periodic: [bool; D]) -> Result<Self, DomainError> {
        for axis in 0..D {
            let (lo, hi) = (min[axis], max[axis]);
            if !lo.is_finite() || !hi.is_finite() {
                return Err(DomainError::NotFinite { axis, min: lo, max: hi });
            }
            if hi <= lo {
                return Err(DomainError::Empty { axis, min: lo, max: hi });
            }
        }
        Ok(Self { min, max, periodic })
    }

    /// Lower corner [m].
    pub fn min(&self) -> &Vector<D> {
        &self.min
    }

    /// Upper corner [m].
    pub fn max(&self) -> &Vector<D> {
        &self.max
    }

    /// Which axes are periodic.
    pub fn periodic(&self) -> &[bool; D] {
        &self.periodic
    }

    /// Edge lengths [m].
    pub fn lengths(&self) -> Vector<D> {
        self.max - self.min
    }

    /// Whether `x` lies in the half-open box `[min, max)` on every axis.
    pub fn contains(&self, x: &Vector<D>) -> bool {
        (0..D).all(|a| x[a] >= self.min[a] && x[a] < self.max[a])
    }

    /// `x` brought back into the box along the periodic axes (other axes untouched).
    pub fn wrap(&self, x: &Vector<D>) -> Vector<D> {
        let mut wrapped = *x;
        for a in 0..D {
            if self.periodic[a] {
                let length = self.max[a] - self.min[a];
                let mut offset = (wrapped[a] - self.min[a]).rem_euclid(length);
                // rem_euclid can round up to exactly `length` for tiny negative offsets.
                if offset >= length {
                    offset = 0.0;
                }
                wrapped[a] = self.min[a] + offset;
            }
        }
        wrapped
    }

    /// The displacement `x_i − x_j` [m], by the minimum-image convention on periodic axes.
    ///
    /// Both points are assumed inside the box on the periodic axes, so that a single
    /// correction by one period suffices.
    #[inline(always)]
    pub fn displacement(&self, x_i: &Vector<D>, x_j: &Vector<D>) -> Vector<D> {
        let mut d = x_i - x_j;
        for a in 0..D {
            if self.periodic[a] {
                let length = self.max[a] - self.min[a];
                if d[a] > 0.5 * length {
                    d[a] -= length;
                } else if d[a] < -0.5 * length {
                    d[a] += length;
                }
            }
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_empty_and_infinite_boxes() {
        let err = Domain::<2>::new(Vector::<2>::new(0.0, 0.0), Vector::<2>::new(1.0, 0.0), [false; 2]);
        assert_eq!(err, Err(DomainError::Empty { axis: 1, min: 0.0, max: 0.0 }));
        let err = Domain::<2>::new(Vector::<2>::new(0.0, 0.0), Vector::<2>::new(f64::NAN, 1.0), [false; 2]);
        assert!(matches!(err, Err(DomainError::NotFinite { axis: 0, .. })));
    }

    #[test]
    fn minimum_image_on_periodic_axes_only() {
        let d = Domain::<2>::new(Vector::<2>::zeros(), Vector::<2>::new(1.0, 1.0), [true, false]).unwrap();
        let r = d.displacement(&Vector::<2>::new(0.05, 0.05), &Vector::<2>::new(0.95, 0.95));
        assert!((r[0] - 0.1).abs() < 1e-15);
        assert!((r[1] + 0.9).abs() < 1e-15);
    }

    #[test]
    fn wrap_stays_in_box() {
        let d = Domain::<3>::new(Vector::<3>::zeros(), Vector::<3>::repeat(2.0), [true; 3]).unwrap();
        for x in [-1e-18, -2.0, 2.0, 4.5, -0.5] {
            let w = d.wrap(&Vector::<3>::repeat(x));
            assert!(d.contains(&w), "{x} wrapped to {w}");
        }
    }
}
