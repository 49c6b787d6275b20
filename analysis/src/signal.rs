//! Time series: centred moving averages, peaks in a window and the RMS of the high-pass part
//! (for pressure signals sampled by probes, compared with a smoother experimental record).

use crate::error::{AnalysisError, Result};

fn check(time: &[f64], values: &[f64], window: f64) -> Result<()> {
    if time.len() != values.len() {
        return Err(AnalysisError::LengthMismatch { what: "values".into(), expected: time.len(), found: values.len() });
    }
    if time.is_empty() {
        return Err(AnalysisError::Empty("time series".into()));
    }
    if !(window.is_finite() && window >= 0.0) {
        return Err(AnalysisError::InvalidArgument(format!("window must be finite and ≥ 0, got {window}")));
    }
    if time.iter().any(|t| !t.is_finite()) || time.windows(2).any(|w| w[1] < w[0]) {
        return Err(AnalysisError::InvalidArgument("time must be ascending and finite".into()));
    }
    Ok(())
}

/// The centred moving average of `values` over `[t − window/2, t + window/2]` at every sample
/// time (fewer samples at the ends). Time need not be uniform: each average is the mean of the
/// samples in the window, found by two running pointers (linear time).
pub fn moving_average(time: &[f64], values: &[f64], window: f64) -> Result<Vec<f64>> {
    check(time, values, window)?;
    let half = 0.5 * window;
    let (mut lo, mut hi, mut sum) = (0usize, 0usize, 0.0);
    let mut out = Vec::with_capacity(time.len());
    for &t in time {
        while hi < time.len() && time[hi] <= t + half {
            sum += values[hi];
            hi += 1;
        }
        while time[lo] < t - half {
            sum -= values[lo];
            lo += 1;
        }
        out.push(sum / (hi - lo) as f64);
    }
    Ok(out)
}

/// The largest value with `from ≤ t ≤ to`, as `(t, value)`; `None` if no sample lies there.
pub fn peak_in(time: &[f64], values: &[f64], from: f64, to: f64) -> Option<(f64, f64)> {
    time.iter().zip(values).filter(|(t, v)| **t >= from && **t <= to && v.is_finite()).fold(
        None,
        |best: Option<(f64, f64)>, (t, v)| match best {
            Some((_, b)) if b >= *v => best,
            _ => Some((*t, *v)),
        },
    )
}

/// The first impact of a signal that rests near zero before it: the first sample with
/// `from ≤ t ≤ to` that reaches `threshold` (the arrival), and the largest value over
/// `[arrival, arrival + duration]` (the peak). `None` if no sample there reaches the threshold.
///
/// A wall-pressure record after an impact can later rise above its impact peak (the run-up
/// settling on the wall); the largest value of a wide window then names that, not the impact.
pub fn first_impact(
    time: &[f64],
    values: &[f64],
    window: (f64, f64),
    threshold: f64,
    duration: f64,
) -> Option<FirstImpact> {
    let (from, to) = window;
    let arrival = time.iter().zip(values).find(|(t, v)| **t >= from && **t <= to && **v >= threshold)?.0;
    let (time_of_peak, peak) = peak_in(time, values, *arrival, arrival + duration)?;
    Some(FirstImpact { arrival: *arrival, time: time_of_peak, peak })
}

/// What [`first_impact`] finds, in the units of the series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstImpact {
    /// The first time the signal reaches the threshold.
    pub arrival: f64,
    /// The time of the peak.
    pub time: f64,
    /// The peak value.
    pub peak: f64,
}

/// RMS of `values − moving_average(values, window)`: the noise above the frequency `1/window`.
pub fn high_pass_rms(time: &[f64], values: &[f64], window: f64) -> Result<f64> {
    let smooth = moving_average(time, values, window)?;
    let sum: f64 = values.iter().zip(&smooth).map(|(v, s)| (v - s) * (v - s)).sum();
    Ok((sum / values.len() as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_impact_is_the_peak_after_arrival_not_a_later_larger_value() {
        // Zero, an impact peak of 0.7 at t = 1.2 decaying to 0.5, then a rise to 0.9 at t = 3.
        let time: Vec<f64> = (0..401).map(|k| k as f64 * 0.01).collect();
        let signal: Vec<f64> = time
            .iter()
            .map(|&t| match t {
                t if t < 1.0 => 0.0,
                t if t < 1.2 => 3.5 * (t - 1.0),
                t if t < 1.6 => 0.7 - 0.5 * (t - 1.2),
                t => 0.5 + 0.4 * ((t - 1.6) / 1.4).min(1.0),
            })
            .collect();
        let impact = first_impact(&time, &signal, (0.5, 4.0), 0.1, 0.5).unwrap();
        assert!((impact.arrival - 1.03).abs() < 1e-9, "{impact:?}");
        assert!((impact.time - 1.2).abs() < 1e-9 && (impact.peak - 0.7).abs() < 1e-9, "{impact:?}");
        assert!((peak_in(&time, &signal, 0.5, 4.0).unwrap().1 - 0.9).abs() < 1e-9);
        assert_eq!(first_impact(&time, &signal, (0.5, 0.9), 0.1, 0.5), None);
    }

    #[test]
    fn a_moving_average_keeps_a_line_and_removes_an_alternation() {
        let time: Vec<f64> = (0..101).map(|k| k as f64 * 0.01).collect();
        let line: Vec<f64> = time.iter().map(|t| 2.0 * t + 1.0).collect();
        let averaged = moving_average(&time, &line, 0.1 + 1e-9).unwrap();
        // Interior points see a symmetric window: the line is kept exactly.
        for k in 10..91 {
            assert!((averaged[k] - line[k]).abs() < 1e-12, "{k}");
        }
        let alternating: Vec<f64> = (0..101).map(|k| if k % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let averaged = moving_average(&time, &alternating, 0.1 + 1e-9).unwrap();
        // 11 samples in each interior window: ±1/11.
        assert!(averaged[10..91].iter().all(|a| a.abs() <= 1.0 / 11.0 + 1e-12));
        let rms = high_pass_rms(&time, &alternating, 0.1 + 1e-9).unwrap();
        // |v − s| ≤ 1 + 1/6 (six samples in the windows at the ends).
        assert!(rms > 0.9 && rms < 1.0 + 1.0 / 6.0, "{rms}");
        // A line is kept except at the ends, where the one-sided windows are off by
        // 0.05, 0.04, …, 0.01 (five samples at each end): RMS √(0.011/101) = 0.0104.
        let rms = high_pass_rms(&time, &line, 0.1 + 1e-9).unwrap();
        assert!((rms - (0.011f64 / 101.0).sqrt()).abs() < 1e-9, "{rms}");
    }

    #[test]
    fn peaks_and_bad_input() {
        let time = [0.0, 1.0, 2.0, 3.0];
        let values = [5.0, 1.0, 3.0, 2.0];
        assert_eq!(peak_in(&time, &values, 0.5, 3.0), Some((2.0, 3.0)));
        assert_eq!(peak_in(&time, &values, 3.5, 4.0), None);
        assert!(moving_average(&time, &values[..3], 1.0).is_err());
        assert!(moving_average(&[1.0, 0.0], &[1.0, 2.0], 1.0).is_err());
        assert!(moving_average(&time, &values, f64::NAN).is_err());
    }
}
