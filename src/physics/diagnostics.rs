//! Diagnostics of a run, sampled as time series at the scene's cadence: the unwrapped motor angle
//! (whose slope is the motor frequency of Table 2 and Fig. 9), the tip, its height relative to the
//! motor end, the bend angle, the tip's azimuth about the axis (whose slope is the crankshafting
//! rate chi), the elastic energy, the largest point speed, and the motor's torque.

use crate::physics::model::{Model, State};

/// Names of the sampled quantities with their units, in the order of [`Sample::values`].
pub const NAMES: [&str; 13] = [
    "step",
    "time_s",
    "motor_angle_rad",
    "tip_x_nm",
    "tip_y_nm",
    "tip_z_nm",
    "tip_height_nm",
    "bend_angle_deg",
    "tip_azimuth_rad",
    "tip_distance_from_axis_nm",
    "elastic_energy_erg",
    "max_speed_cm_per_s",
    "motor_torque_dyne_cm",
];

/// One sample of the diagnostics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Step number.
    pub step: u64,
    /// Simulated time (s).
    pub time_s: f64,
    /// Unwrapped rotation angle of the outer motor points about the axis since t = 0 (rad).
    pub motor_angle_rad: f64,
    /// Tip position: centroid of the last ring of 11 subunits of both layers (nm, box frame).
    pub tip_nm: [f64; 3],
    /// Height of the tip above the top of the motor part (nm); negative once the tip has
    /// "fallen down" below the motor (overwhirling).
    pub tip_height_nm: f64,
    /// Angle between the motor axis (+z) and the tangent at the free end (degrees, 0..180).
    pub bend_angle_deg: f64,
    /// Unwrapped azimuth of the tip about the motor axis (rad); its slope is chi.
    pub tip_azimuth_rad: f64,
    /// Distance of the tip from the motor axis (nm).
    pub tip_distance_from_axis_nm: f64,
    /// Elastic energy (4.6) including the axis springs (erg).
    pub elastic_energy_erg: f64,
    /// Largest point speed (cm/s).
    pub max_speed_cm_per_s: f64,
    /// Torque of the motor force about the axis (dyne cm).
    pub motor_torque_dyne_cm: f64,
}

impl Sample {
    /// The values in the order of [`NAMES`].
    pub fn values(&self) -> [f64; 13] {
        [
            self.step as f64,
            self.time_s,
            self.motor_angle_rad,
            self.tip_nm[0],
            self.tip_nm[1],
            self.tip_nm[2],
            self.tip_height_nm,
            self.bend_angle_deg,
            self.tip_azimuth_rad,
            self.tip_distance_from_axis_nm,
            self.elastic_energy_erg,
            self.max_speed_cm_per_s,
            self.motor_torque_dyne_cm,
        ]
    }
}

/// Returns `angle` shifted by a multiple of 2 pi to lie within pi of `previous`.
pub fn unwrap_angle(previous: f64, angle: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    previous + (angle - previous + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI
}

/// Centroid (cm) of the points of subunits `range` in both layers.
fn ring_centroid(model: &Model, positions: &[[f64; 3]], range: std::ops::Range<usize>) -> [f64; 3] {
    let n = model.lattice.layer_size();
    let mut c = [0.0; 3];
    let count = 2 * range.len();
    for i in range {
        for k in [i, n + i] {
            for a in 0..3 {
                c[a] += positions[k][a];
            }
        }
    }
    c.map(|v| v / count as f64)
}

/// Samples the diagnostics of `state`, and updates its unwrapped angles (so that the next sample
/// unwraps against this one). `elastic_energy` and `max_speed` are those of the last step.
pub fn sample(model: &Model, state: &mut State) -> Sample {
    let to_nm = crate::physics::units::to_nm;
    let axis = model.axis();
    // Motor angle: the rotation that best maps the reference motor ring onto the current one,
    // atan2(sum r0 x r, sum r0 . r), unwrapped against the last sample.
    let (mut cross, mut dot) = (0.0, 0.0);
    for (&k, r0) in model
        .lattice
        .motor_points
        .iter()
        .zip(model.motor_reference())
    {
        let p = state.positions[k as usize];
        let r = [p[0] - axis[0], p[1] - axis[1]];
        cross += r0[0] * r[1] - r0[1] * r[0];
        dot += r0[0] * r[0] + r0[1] * r[1];
    }
    state.motor_angle = unwrap_angle(state.motor_angle, cross.atan2(dot));
    let n = model.lattice.layer_size();
    let tip = ring_centroid(model, &state.positions, n - 11..n);
    let below = ring_centroid(model, &state.positions, n - 22..n - 11);
    let t = [tip[0] - below[0], tip[1] - below[1], tip[2] - below[2]];
    let bend = (t[2] / (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees();
    let (dx, dy) = (tip[0] - axis[0], tip[1] - axis[1]);
    state.tip_azimuth = unwrap_angle(state.tip_azimuth, dy.atan2(dx));
    let torque = model.motor_torque(&state.positions);
    let last = model.last_step();
    Sample {
        step: state.step,
        time_s: state.time,
        motor_angle_rad: state.motor_angle,
        tip_nm: tip.map(to_nm),
        tip_height_nm: to_nm(tip[2] - model.motor_top_z()),
        bend_angle_deg: bend,
        tip_azimuth_rad: state.tip_azimuth,
        tip_distance_from_axis_nm: to_nm(dx.hypot(dy)),
        elastic_energy_erg: last.elastic_energy,
        max_speed_cm_per_s: last.max_speed,
        motor_torque_dyne_cm: torque,
    }
}

/// Least-squares slope of `y` against `t` over the samples with t in [t0, t1]; `None` with
/// fewer than two samples there. The motor frequency of Fig. 9 is the slope of the motor angle
/// over a window after the start-up and before big changes (rad/s; divide by 2 pi for Hz).
pub fn slope(t: &[f64], y: &[f64], window: [f64; 2]) -> Option<f64> {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(y)
        .filter(|(&t, _)| t >= window[0] && t <= window[1])
        .map(|(&t, &y)| (t, y))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let (mt, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mt).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mt) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unwrap_follows_the_nearest_branch() {
        assert!((unwrap_angle(3.0, -3.0) - (-3.0 + std::f64::consts::TAU)).abs() < 1e-12);
        assert!((unwrap_angle(-3.0, 3.0) - (3.0 - std::f64::consts::TAU)).abs() < 1e-12);
        let mut a = 0.0;
        for i in 1..1000 {
            let true_angle = 0.05 * i as f64;
            a = unwrap_angle(a, true_angle.sin().atan2(true_angle.cos()));
            assert!((a - true_angle).abs() < 1e-9);
        }
    }

    #[test]
    fn slope_of_a_line_is_its_slope() {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|t| 2.5 * t + 1.0).collect();
        assert!((slope(&t, &y, [1.0, 4.0]).unwrap() - 2.5).abs() < 1e-12);
        assert_eq!(slope(&t, &y, [10.0, 11.0]), None);
    }
}
