//! The flagellum lattice of the paper's section 3, reconstructed from the structure of the E. coli
//! flagellar filament (docs/model.md).
//!
//! - Subunit n = 0..N-1 sits at angle theta_n = n * 4 pi / 11 and height z_n = n * rise on two
//!   concentric layers (outer radius 11.5 nm, inner radius 4.45 nm). Subunits n and n + 11 lie on
//!   the same protofilament, exactly axial.
//! - In-layer springs ("eight directions", Fig. 2) join n to n ± 1, n ± 5, n ± 6 and n ± 11 (the 1-,
//!   5-, 6- and 11-start families) in each layer.
//! - Inter-layer springs (Fig. 3) join outer n to inner n (P-P0) and to inner n ± 1, n ± 5, n ± 6,
//!   n ± 11 (P1..P8).
//! - Every spring has stiffness S0 and a rest length equal to its length in the straight
//!   configuration, which is therefore a zero-energy equilibrium (section 3).
//! - The motor part is subunits 0..M-1 (M = 100: 99 rises = 46.8 nm = 9 protofilament repeats).
//!   The motor force acts on the outer motor points; each inner motor point is tied by a stiff
//!   radial spring (rest length = inner radius) to a fixed point on the axis at its own height, so
//!   rotation about the axis stays free (Fig. 5).
//!
//! Positions are in cm, in the filament's own frame: the axis is the z axis through the origin and
//! subunit 0 is at z = 0. A scene translates the lattice into its box.

use serde::{Deserialize, Serialize};

use crate::physics::param::{require_positive, ParamError};
use crate::physics::units::nm;

/// Geometry and stiffness of the lattice, in the units their names carry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct LatticeParams {
    /// Subunits per layer, N. Default 589: N - 1 = 588 rises span 277.9 nm, the paper's
    /// L_f = 278.2 nm to within one rise, and the free part above the motor is 489 rises =
    /// 231.2 nm, the length that reproduces the paper's (6.3).
    pub subunits_per_layer: usize,
    /// Radius of the outer layer (nm). Default 11.5 nm: the filament diameter of 23 nm (Table 1).
    pub outer_radius_nm: f64,
    /// Radius of the inner layer (nm). Default 4.45 nm: half of the "about 8.9 nm" diameter of
    /// the hollow central channel (section 3).
    pub inner_radius_nm: f64,
    /// Axial rise per subunit (nm). Default 0.4727 nm = 5.2 nm / 11: the 5.2 nm repeat along a
    /// protofilament shared by 11 subunits.
    pub rise_nm: f64,
    /// Number of protofilaments: subunit n and n + protofilaments lie on the same protofilament.
    /// Default 11. The azimuthal step between consecutive subunits is 4 pi / protofilaments
    /// (11 subunits in exactly two turns of the 1-start helix).
    pub protofilaments: usize,
    /// Subunits per layer in the motor part, M (subunits 0..M-1). Default 100: 99 rises = 46.8 nm.
    pub motor_subunits: usize,
    /// Spring stiffness S0 (dyne/cm). Default 1e-4 dyne/cm (Table 3).
    pub stiffness_dyne_per_cm: f64,
    /// Stiffness of the radial axis springs of the motor part, in units of S0. Default 10: stiff
    /// enough to hold the motor on its axis, and at the paper's dt = 5e-6 s at 39 % of the
    /// explicit scheme's stability limit (docs/model.md; 25 S0 is about the limit).
    pub axis_stiffness_per_s0: f64,
}

impl Default for LatticeParams {
    fn default() -> Self {
        LatticeParams {
            subunits_per_layer: 589,
            outer_radius_nm: 11.5,
            inner_radius_nm: 4.45,
            rise_nm: 0.4727,
            protofilaments: 11,
            motor_subunits: 100,
            stiffness_dyne_per_cm: 1e-4,
            axis_stiffness_per_s0: 10.0,
        }
    }
}

/// Offsets in subunit number of the in-layer spring families (1-, 5-, 6- and 11-start), and of
/// the inter-layer springs P1..P8 (each taken with both signs; P0 is offset 0).
const FAMILY_OFFSETS: [usize; 4] = [1, 5, 6, 11];

impl LatticeParams {
    /// The parameters that determine the lattice's geometry (positions, links, rest lengths):
    /// these with the stiffnesses set to zero.
    pub fn geometry(&self) -> LatticeParams {
        LatticeParams {
            stiffness_dyne_per_cm: 0.0,
            axis_stiffness_per_s0: 0.0,
            ..self.clone()
        }
    }

    /// Checks every parameter; the error names the parameter and the allowed range.
    pub fn validate(&self) -> Result<(), ParamError> {
        require_positive("outer_radius_nm", self.outer_radius_nm)?;
        require_positive("inner_radius_nm", self.inner_radius_nm)?;
        if self.inner_radius_nm >= self.outer_radius_nm {
            return Err(ParamError::new(
                "inner_radius_nm",
                self.inner_radius_nm,
                format!(
                    "must be smaller than outer_radius_nm = {}",
                    self.outer_radius_nm
                ),
            ));
        }
        require_positive("rise_nm", self.rise_nm)?;
        if self.protofilaments != 11 {
            return Err(ParamError::new(
                "protofilaments",
                self.protofilaments,
                "must be 11: the 1-, 5-, 6- and 11-start spring families of section 3 assume 11 protofilaments",
            ));
        }
        let max_offset = FAMILY_OFFSETS[FAMILY_OFFSETS.len() - 1];
        if self.motor_subunits <= max_offset {
            return Err(ParamError::new(
                "motor_subunits",
                self.motor_subunits,
                format!("must be more than {max_offset}, so the motor part holds at least one full turn of every spring family"),
            ));
        }
        let min_n = self.motor_subunits + max_offset + 1;
        if self.subunits_per_layer < min_n {
            return Err(ParamError::new(
                "subunits_per_layer",
                self.subunits_per_layer,
                format!(
                    "must be at least motor_subunits + {} = {min_n}, so a free part exists above the motor",
                    max_offset + 1
                ),
            ));
        }
        require_positive("stiffness_dyne_per_cm", self.stiffness_dyne_per_cm)?;
        require_positive("axis_stiffness_per_s0", self.axis_stiffness_per_s0)?;
        Ok(())
    }
}

/// The two layers of the filament.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Layer {
    /// The outer surface, radius 11.5 nm; carries the motor force.
    Outer,
    /// The inner surface, radius 4.45 nm; tied to the axis in the motor part.
    Inner,
}

/// What a link joins, for reports and for naming the stiffest links.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LinkKind {
    /// A spring within one layer joining subunit n to n + offset (offset 1, 5, 6 or 11).
    InLayer {
        /// The layer.
        layer: Layer,
        /// The spring family: the offset in subunit number.
        offset: u8,
    },
    /// A spring from outer subunit n to inner subunit n + offset (offset 0 is P-P0).
    InterLayer {
        /// Offset in subunit number, in -11..=11.
        offset: i8,
    },
}

/// One elastic link of the link table (section 4): points `k1` and `k2`, rest length `L0` (cm),
/// stiffness `S0` (dyne/cm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// First point.
    pub k1: u32,
    /// Second point.
    pub k2: u32,
    /// Rest length L0(l) (cm): the link's length in the straight configuration.
    pub rest_length: f64,
    /// Stiffness S0 (dyne/cm).
    pub stiffness: f64,
    /// What the link joins.
    pub kind: LinkKind,
}

/// A stiff radial spring from an inner motor point to a fixed point on the axis (Fig. 5). The
/// fixed point never moves and spreads no force to the fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisSpring {
    /// The inner motor point.
    pub point: u32,
    /// The fixed point on the axis (cm), at the point's own height.
    pub anchor: [f64; 3],
    /// Rest length (cm): the inner radius.
    pub rest_length: f64,
    /// Stiffness (dyne/cm).
    pub stiffness: f64,
}

/// The lattice in its straight, zero-energy configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Lattice {
    /// The parameters it was built from.
    pub params: LatticeParams,
    /// Point positions (cm): outer layer points 0..N, inner layer points N..2N, subunit order.
    pub positions: Vec<[f64; 3]>,
    /// The link table, in a deterministic order (see [`Lattice::build`]).
    pub links: Vec<Link>,
    /// The axis springs of the motor part, one per inner motor point.
    pub axis_springs: Vec<AxisSpring>,
    /// The outer motor points, where the motor force c T_mot acts (2.2).
    pub motor_points: Vec<u32>,
}

impl Lattice {
    /// Builds the straight lattice.
    ///
    /// The link table lists, in this order: the in-layer links of the outer layer, then of the
    /// inner layer, each by family offset (1, 5, 6, 11) and then by subunit; then the inter-layer
    /// links by offset (0, -1, +1, -5, +5, -6, +6, -11, +11) and then by outer subunit. The same
    /// parameters therefore always give the same table, byte for byte.
    pub fn build(params: &LatticeParams) -> Result<Lattice, ParamError> {
        params.validate()?;
        let n = params.subunits_per_layer;
        let positions: Vec<[f64; 3]> = [params.outer_radius_nm, params.inner_radius_nm]
            .iter()
            .flat_map(|&r_nm| (0..n).map(move |i| subunit_position(params, nm(r_nm), i)))
            .collect();
        let s0 = params.stiffness_dyne_per_cm;
        let mut links = Vec::with_capacity(9 * n + 8 * n);
        let push = |links: &mut Vec<Link>, k1: usize, k2: usize, kind: LinkKind| {
            links.push(Link {
                k1: k1 as u32,
                k2: k2 as u32,
                rest_length: distance(positions[k1], positions[k2]),
                stiffness: s0,
                kind,
            })
        };
        for (layer, base) in [(Layer::Outer, 0), (Layer::Inner, n)] {
            for &d in &FAMILY_OFFSETS {
                for i in 0..n - d {
                    push(
                        &mut links,
                        base + i,
                        base + i + d,
                        LinkKind::InLayer {
                            layer,
                            offset: d as u8,
                        },
                    );
                }
            }
        }
        let inter_offsets = std::iter::once(0i64)
            .chain(FAMILY_OFFSETS.iter().flat_map(|&d| [-(d as i64), d as i64]));
        for d in inter_offsets {
            for i in 0..n as i64 {
                let j = i + d;
                if (0..n as i64).contains(&j) {
                    push(
                        &mut links,
                        i as usize,
                        n + j as usize,
                        LinkKind::InterLayer { offset: d as i8 },
                    );
                }
            }
        }
        let r_in = nm(params.inner_radius_nm);
        let axis_springs = (0..params.motor_subunits)
            .map(|i| AxisSpring {
                point: (n + i) as u32,
                anchor: [0.0, 0.0, positions[n + i][2]],
                rest_length: r_in,
                stiffness: params.axis_stiffness_per_s0 * s0,
            })
            .collect();
        let motor_points = (0..params.motor_subunits as u32).collect();
        Ok(Lattice {
            params: params.clone(),
            positions,
            links,
            axis_springs,
            motor_points,
        })
    }

    /// Number of IB points (both layers), 2N.
    pub fn point_count(&self) -> usize {
        self.positions.len()
    }

    /// Subunits per layer, N.
    pub fn layer_size(&self) -> usize {
        self.params.subunits_per_layer
    }

    /// The layer and subunit number of point k.
    pub fn layer_of(&self, k: usize) -> (Layer, usize) {
        let n = self.layer_size();
        if k < n {
            (Layer::Outer, k)
        } else {
            (Layer::Inner, k - n)
        }
    }

    /// Whether point k belongs to the motor part (either layer).
    pub fn is_motor(&self, k: usize) -> bool {
        self.layer_of(k).1 < self.params.motor_subunits
    }

    /// Height of the top of the motor part, z of subunit M - 1 (cm).
    pub fn motor_top(&self) -> f64 {
        nm(self.params.rise_nm) * (self.params.motor_subunits - 1) as f64
    }

    /// Length of the filament, (N - 1) rises (cm).
    pub fn length(&self) -> f64 {
        nm(self.params.rise_nm) * (self.layer_size() - 1) as f64
    }

    /// Length of the free (non-motor) part, from the top of the motor to the tip (cm).
    pub fn free_length(&self) -> f64 {
        self.length() - self.motor_top()
    }

    /// The link table as bytes (k1, k2 as u32; rest length and stiffness as f64; little endian),
    /// followed by the axis springs: what determines the lattice's elasticity, for content keys.
    pub fn link_table_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.links.len() * 24 + self.axis_springs.len() * 44);
        for l in &self.links {
            out.extend_from_slice(&l.k1.to_le_bytes());
            out.extend_from_slice(&l.k2.to_le_bytes());
            out.extend_from_slice(&l.rest_length.to_le_bytes());
            out.extend_from_slice(&l.stiffness.to_le_bytes());
        }
        for a in &self.axis_springs {
            out.extend_from_slice(&a.point.to_le_bytes());
            for c in a.anchor {
                out.extend_from_slice(&c.to_le_bytes());
            }
            out.extend_from_slice(&a.rest_length.to_le_bytes());
            out.extend_from_slice(&a.stiffness.to_le_bytes());
        }
        out
    }
}

/// Position (cm) of subunit `i` on the layer of radius `r` (cm): angle i * 4 pi / 11, height
/// i * rise.
fn subunit_position(params: &LatticeParams, r: f64, i: usize) -> [f64; 3] {
    let theta = i as f64 * 4.0 * std::f64::consts::PI / params.protofilaments as f64;
    [
        r * theta.cos(),
        r * theta.sin(),
        nm(params.rise_nm) * i as f64,
    ]
}

/// Euclidean distance between two points.
pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_lattice_has_the_papers_size() {
        let lat = Lattice::build(&LatticeParams::default()).unwrap();
        assert_eq!(lat.point_count(), 1178);
        // in-layer: 2 (4N - 23); inter-layer: 9N - 46.
        assert_eq!(lat.links.len(), 2 * (4 * 589 - 23) + 9 * 589 - 46);
        assert_eq!(lat.axis_springs.len(), 100);
        assert_eq!(lat.motor_points.len(), 100);
        assert!((crate::physics::units::to_nm(lat.motor_top()) - 46.797).abs() < 1e-3);
    }

    #[test]
    fn protofilament_neighbours_are_axial() {
        let lat = Lattice::build(&LatticeParams::default()).unwrap();
        let (a, b) = (lat.positions[3], lat.positions[14]);
        assert!((a[0] - b[0]).abs() < 1e-18 && (a[1] - b[1]).abs() < 1e-18);
    }

    #[test]
    fn rest_lengths_match_the_straight_configuration() {
        let lat = Lattice::build(&LatticeParams::default()).unwrap();
        for l in &lat.links {
            let d = distance(lat.positions[l.k1 as usize], lat.positions[l.k2 as usize]);
            assert_eq!(d, l.rest_length);
            assert!(d > 0.0);
        }
    }

    #[test]
    fn same_parameters_give_the_same_bytes() {
        let a = Lattice::build(&LatticeParams::default()).unwrap();
        let b = Lattice::build(&LatticeParams::default()).unwrap();
        assert_eq!(a.link_table_bytes(), b.link_table_bytes());
        let c = Lattice::build(&LatticeParams {
            inner_radius_nm: 4.5,
            ..Default::default()
        })
        .unwrap();
        assert_ne!(a.link_table_bytes(), c.link_table_bytes());
    }

    #[test]
    fn bad_parameters_name_the_parameter() {
        let cases: Vec<(LatticeParams, &str)> = vec![
            (
                LatticeParams {
                    outer_radius_nm: 0.0,
                    ..Default::default()
                },
                "outer_radius_nm",
            ),
            (
                LatticeParams {
                    inner_radius_nm: -1.0,
                    ..Default::default()
                },
                "inner_radius_nm",
            ),
            (
                LatticeParams {
                    inner_radius_nm: 11.5,
                    ..Default::default()
                },
                "inner_radius_nm",
            ),
            (
                LatticeParams {
                    rise_nm: 0.0,
                    ..Default::default()
                },
                "rise_nm",
            ),
            (
                LatticeParams {
                    rise_nm: f64::NAN,
                    ..Default::default()
                },
                "rise_nm",
            ),
            (
                LatticeParams {
                    subunits_per_layer: 100,
                    ..Default::default()
                },
                "subunits_per_layer",
            ),
            (
                LatticeParams {
                    motor_subunits: 5,
                    ..Default::default()
                },
                "motor_subunits",
            ),
            (
                LatticeParams {
                    protofilaments: 13,
                    ..Default::default()
                },
                "protofilaments",
            ),
            (
                LatticeParams {
                    stiffness_dyne_per_cm: -1e-4,
                    ..Default::default()
                },
                "stiffness_dyne_per_cm",
            ),
            (
                LatticeParams {
                    axis_stiffness_per_s0: 0.0,
                    ..Default::default()
                },
                "axis_stiffness_per_s0",
            ),
        ];
        for (p, name) in cases {
            let e = Lattice::build(&p).unwrap_err();
            assert_eq!(e.name, name);
            assert!(
                e.to_string().contains(name) && e.to_string().contains("must"),
                "{e}"
            );
        }
    }
}
