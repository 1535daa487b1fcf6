//! Lidar scan patterns: which beams fire, in which direction and when, and where each lands in
//! the range image. Built once per run on the CPU (a table), turned into rays by the ray pass.

use std::path::Path;

use crate::error::{Error, Result};
use crate::sensor::lidar::layout::GpuLidarBeam;

/// A scan pattern: beams in firing order and the range-image shape.
#[derive(Debug, Clone, PartialEq)]
pub struct Pattern {
    /// Beams in firing order.
    pub beams: Vec<GpuLidarBeam>,
    /// Range-image rows (rings).
    pub rings: u32,
    /// Range-image columns.
    pub columns: u32,
    /// Elevation of each ring, lowest first, degrees.
    pub ring_elevations_deg: Vec<f64>,
    /// Time from the first to the last firing, s.
    pub duration_s: f64,
}

/// Ring index of each elevation: rank among the distinct elevations, lowest first.
fn rings_of(elevations: &[f64]) -> (Vec<u32>, Vec<f64>) {
    let mut distinct: Vec<f64> = elevations.to_vec();
    distinct.sort_by(|a, b| a.total_cmp(b));
    distinct.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let ring =
        elevations.iter().map(|e| distinct.iter().position(|d| (d - e).abs() < 1e-9).unwrap_or(0) as u32).collect();
    (ring, distinct)
}

fn beam(az_deg: f64, el_deg: f64, time_s: f64, ring: u32, column: u32) -> GpuLidarBeam {
    GpuLidarBeam {
        azimuth: az_deg.to_radians() as f32,
        elevation: el_deg.to_radians() as f32,
        time: time_s as f32,
        index: 0,
        ring,
        column,
        _pad: [0; 2],
    }
}

fn finish(mut beams: Vec<GpuLidarBeam>, rings: u32, columns: u32, ring_elevations_deg: Vec<f64>) -> Pattern {
    beams.sort_by(|a, b| a.time.total_cmp(&b.time));
    for (i, b) in beams.iter_mut().enumerate() {
        b.index = i as u32;
    }
    let duration_s = beams.last().map_or(0.0, |b| b.time as f64);
    Pattern { beams, rings, columns, ring_elevations_deg, duration_s }
}

/// A planar scanner: one beam at elevation 0 sweeping `fov_deg` centred on x (right to left,
/// counter-clockwise seen from above) in steps of `step_deg`, the mirror turning at `rate_hz`.
pub fn planar(fov_deg: f64, step_deg: f64, rate_hz: f64) -> Pattern {
    let n = (fov_deg / step_deg + 1e-6).floor() as u32 + 1;
    let beams = (0..n)
        .map(|i| {
            let az = -fov_deg / 2.0 + i as f64 * step_deg;
            beam(az, 0.0, i as f64 * step_deg / 360.0 / rate_hz, 0, i)
        })
        .collect();
    finish(beams, 1, n, vec![0.0])
}

/// A rotating multi-beam scanner: lasers at `elevations_deg` fired in that order at
/// `offsets_s` within each column; `360/step_deg` columns per turn at `rate_hz`. Each beam
/// points where the head is at its firing time (azimuth grows counter-clockwise from x).
pub fn rotating(elevations_deg: &[f64], offsets_s: &[f64], step_deg: f64, rate_hz: f64) -> Pattern {
    let columns = (360.0 / step_deg).round().max(1.0) as u32;
    let column_s = 1.0 / (rate_hz * columns as f64);
    let (ring, distinct) = rings_of(elevations_deg);
    let mut beams = Vec::with_capacity(columns as usize * elevations_deg.len());
    for c in 0..columns {
        for (l, el) in elevations_deg.iter().enumerate() {
            let t = c as f64 * column_s + offsets_s[l];
            beams.push(beam(360.0 * rate_hz * t, *el, t, ring[l], c));
        }
    }
    finish(beams, distinct.len() as u32, columns, distinct)
}

/// A custom pattern from a CSV of `azimuth_deg, elevation_deg, time_s` rows (a header line is
/// allowed). Rings are the distinct elevations; columns number the beams of each ring in time
/// order.
pub fn from_csv(path: &Path, text: &str) -> Result<Pattern> {
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let nums: Option<Vec<f64>> = fields.iter().map(|f| f.parse::<f64>().ok()).collect();
        match nums {
            Some(v)
                if v.len() == 3 && v.iter().all(|x| x.is_finite()) && (-90.0..=90.0).contains(&v[1]) && v[2] >= 0.0 =>
            {
                rows.push((v[0], v[1], v[2]))
            }
            // A header line: no field of it is a number.
            None if rows.is_empty() && i == 0 && fields.iter().all(|f| f.parse::<f64>().is_err()) => continue,
            _ => {
                return Err(Error::format(
                    path,
                    format!(
                        "line {}: expected `azimuth_deg, elevation_deg, time_s` (finite numbers, \
                         elevation within ±90, time ≥ 0), got {line:?}",
                        i + 1
                    ),
                ))
            }
        }
    }
    if rows.is_empty() {
        return Err(Error::format(path, "the pattern has no beams"));
    }
    let (ring, distinct) = rings_of(&rows.iter().map(|r| r.1).collect::<Vec<_>>());
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&a, &b| rows[a].2.total_cmp(&rows[b].2));
    let mut next_col = vec![0u32; distinct.len()];
    let mut beams = Vec::with_capacity(rows.len());
    for i in order {
        let r = ring[i] as usize;
        beams.push(beam(rows[i].0, rows[i].1, rows[i].2, ring[i], next_col[r]));
        next_col[r] += 1;
    }
    let columns = next_col.iter().copied().max().unwrap_or(1);
    Ok(finish(beams, distinct.len() as u32, columns, distinct))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SICK LMS 200 at 0.5°: 180/0.5 + 1 = 361 beams from −90° to +90°.
    #[test]
    fn sick_has_361_beams() {
        let p = planar(180.0, 0.5, 75.0);
        assert_eq!(p.beams.len(), 361);
        assert!((p.beams[0].azimuth as f64 + std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        assert!((p.beams[360].azimuth as f64 - std::f64::consts::FRAC_PI_2).abs() < 1e-6);
        // 180° of a turn at 75 Hz takes 1/150 s.
        assert!((p.duration_s - 1.0 / 150.0).abs() < 1e-9);
    }

    /// Rings are ranked by elevation whatever the firing order.
    #[test]
    fn rings_follow_elevation() {
        let p = rotating(&[-15.0, 1.0, -13.0, 3.0], &[0.0, 1e-6, 2e-6, 3e-6], 90.0, 10.0);
        assert_eq!(p.rings, 4);
        assert_eq!(p.columns, 4);
        assert_eq!(p.ring_elevations_deg, vec![-15.0, -13.0, 1.0, 3.0]);
        let first: Vec<u32> = p.beams[..4].iter().map(|b| b.ring).collect();
        assert_eq!(first, vec![0, 2, 1, 3]);
    }

    #[test]
    fn csv_rows_and_errors() {
        let p = from_csv(Path::new("p.csv"), "azimuth,elevation,time\n0,0,0\n10,0,0.001\n0,5,0.0005\n").unwrap();
        assert_eq!(p.beams.len(), 3);
        assert_eq!(p.rings, 2);
        assert_eq!(p.columns, 2);
        let e = from_csv(Path::new("p.csv"), "0,0,0\n1,x,0\n").unwrap_err().to_string();
        assert!(e.contains("p.csv") && e.contains("line 2"), "{e}");
        let e = from_csv(Path::new("p.csv"), "0,x,0\n1,0,0\n").unwrap_err().to_string();
        assert!(e.contains("line 1"), "a malformed first row is not a header: {e}");
        let e = from_csv(Path::new("p.csv"), "0,120,0\n").unwrap_err().to_string();
        assert!(e.contains("line 1"), "{e}");
    }
}
