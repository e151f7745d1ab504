//! The lattice's point numbering, which the VTK export, the motor and the diagnostics rely on:
//! points 0..N are the outer layer's subunits from the base, N..2N the inner layer's, and the
//! motor part is the first `motor_subunits` of each layer.

use whirl::physics::lattice::{Lattice, LatticeParams, Layer};

#[test]
fn points_are_numbered_outer_layer_then_inner_layer_from_the_base() {
    let params = LatticeParams {
        subunits_per_layer: 120,
        motor_subunits: 24,
        ..Default::default()
    };
    let lat = Lattice::build(&params).unwrap();
    let n = lat.layer_size();
    assert_eq!((n, lat.point_count()), (120, 240));
    for k in 0..lat.point_count() {
        let (layer, subunit) = lat.layer_of(k);
        let expected = if k < n {
            (Layer::Outer, k)
        } else {
            (Layer::Inner, k - n)
        };
        assert_eq!((layer, subunit), expected, "point {k}");
        assert_eq!(lat.is_motor(k), subunit < 24, "point {k}");
        // The layer is the one at its radius about the straight lattice's axis (x = y = 0):
        // 11.5 nm outside, 4.45 nm inside.
        let p = lat.positions[k];
        let r_nm = p[0].hypot(p[1]) * 1e7;
        let radius = match layer {
            Layer::Outer => 11.5,
            Layer::Inner => 4.45,
        };
        assert!((r_nm - radius).abs() < 1e-6, "point {k}: r = {r_nm} nm");
        // Subunits rise along the axis: the same height in both layers' subunit n.
        assert!(
            (p[2] - lat.positions[subunit][2]).abs() < 1e-15,
            "point {k}: {p:?}"
        );
    }
    // The motor force acts on the outer layer's motor subunits.
    let expected: Vec<u32> = (0..24).collect();
    assert_eq!(lat.motor_points, expected);
}
