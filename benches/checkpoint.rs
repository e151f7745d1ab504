//! Timings of a run checkpoint's way into and out of the store at the paper's resolution: the
//! full scheme's state at 64^3 (the 1178 points of the default lattice and the fluid velocity,
//! [3, 64^3] float64, 6.3 MB). Prints the median of `REPETITIONS` calls, in ms, of
//! - `to checkpoint`: [`state_to_checkpoint`] alone (the arrays built from the state);
//! - `save`: that plus [`Store::write_checkpoint`] (digests, zarr encoding, crc32c, the files
//!   written and fsynced, the rename), what a run pays at each checkpoint;
//! - `load`: [`read_checkpoint`] (decoding and every digest verified) plus
//!   [`checkpoint_to_state`], what a resume or `whirl export` pays per checkpoint.
//!
//! Run with `cargo bench --profile dev --bench checkpoint` (the optimised dev profile, which the
//! other commands' timings use too); the store goes into a temporary folder.

use whirl::physics::model::Model;
use whirl::physics::scene::Scene;
use whirl::store::{read_checkpoint, Store};
use whirl::workflow::stages::{checkpoint_to_state, state_to_checkpoint, StateAttrs};

const REPETITIONS: usize = 15;

/// The median wall time (ms) of `REPETITIONS` calls of `f`, after one warm-up call.
fn median_ms(f: impl FnMut()) -> f64 {
    whirl::cli::bench::median_ms(REPETITIONS, f)
}

fn main() {
    let scene = Scene::default();
    let model = Model::with_threads(&scene, 1).expect("the paper's scene");
    let mut state = model.initial_state();
    // A velocity field with all its bits in use, as a run's is.
    if let Some(u) = &mut state.velocity {
        for (c, comp) in u.iter_mut().enumerate() {
            for (i, v) in comp.iter_mut().enumerate() {
                *v = ((i * 3 + c) as f64 * 1e-3).sin() * 1e-4;
            }
        }
    }
    let attrs = StateAttrs::new("bench", &scene, &state, 0.0);
    let dir = tempfile::tempdir().expect("a temporary folder");
    let store = Store::open(dir.path().join("store")).expect("a new store");
    let group = store.root().join("bench-checkpoint");

    let to_cp = median_ms(|| {
        std::hint::black_box(state_to_checkpoint(&state, &attrs));
    });
    let save = median_ms(|| {
        let cp = state_to_checkpoint(&state, &attrs);
        store.write_checkpoint(&group, &cp).expect("written");
    });
    let load = median_ms(|| {
        let cp = read_checkpoint(&group).expect("read back");
        std::hint::black_box(checkpoint_to_state(&model, &cp, "bench").expect("a state"));
    });
    let back = checkpoint_to_state(&model, &read_checkpoint(&group).unwrap(), "bench").unwrap();
    assert_eq!(back, state, "the state comes back bit for bit");
    println!("checkpoint of the full scheme at 64^3, median of {REPETITIONS} (ms):");
    println!("  to checkpoint {to_cp:8.2}");
    println!("  save          {save:8.2}");
    println!("  load          {load:8.2}");
}
