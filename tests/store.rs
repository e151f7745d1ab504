//! Tests of the checkpoint store: keys, round trips, corruption detection, torn writes, atomic
//! commit, locks, time series cut-back, verify and gc.

use std::collections::HashSet;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::Duration;

mod support;

use serde::Serialize;
use serde_json::json;
use tempfile::TempDir;
use whirl::store::fsio::{self, Replace};
use whirl::store::{
    read_checkpoint, ArrayData, Checkpoint, GcOptions, Key, LockInfo, LockOptions, LockStatus,
    Lookup, Problem, StaleReason, Store, StoreError, TimeSeries,
};

fn store() -> (TempDir, Store) {
    let dir = TempDir::new().unwrap();
    let store = Store::open(dir.path().join("whirl-store")).unwrap();
    (dir, store)
}

fn sample() -> Checkpoint {
    let pts: Vec<[f64; 3]> = (0..7)
        .map(|i| {
            let x = i as f64;
            [x.sin(), x.cos() * 1e-7, 0.1 * x - 3.0]
        })
        .collect();
    Checkpoint::new(json!({
        "key": {"kind": "run", "motor_force_dyne": 2.2e-12, "grid": 64},
        "step": 1000,
        "time_s": 0.005000000000000001,
    }))
    .with("anchors", ArrayData::u32_1d(vec![0, 5, 6, u32::MAX]))
    .with(
        "positions",
        ArrayData::F64 {
            shape: vec![7, 3],
            data: pts.iter().flatten().copied().collect(),
        },
    )
    .with(
        "specials",
        ArrayData::f64_1d(vec![
            f64::NAN,
            -0.0,
            f64::INFINITY,
            f64::MIN_POSITIVE / 4.0,
            f64::from_bits(0x7ff8_dead_beef_0001),
        ]),
    )
    .with(
        "rng",
        ArrayData::u64_1d(vec![u64::MAX, 0, 0x0123_4567_89ab_cdef]),
    )
    .with(
        "offsets",
        ArrayData::i64_1d(vec![i64::MIN, -1, 0, i64::MAX]),
    )
    .with("blob", ArrayData::u8_1d(b"opaque state".to_vec()))
    .with(
        "empty",
        ArrayData::F64 {
            shape: vec![0, 3],
            data: vec![],
        },
    )
    .with(
        "scalar",
        ArrayData::F64 {
            shape: vec![],
            data: vec![42.5],
        },
    )
}

/// The chunk files of an array folder (everything but zarr.json).
fn chunk_files(array_dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![array_dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().unwrap() != "zarr.json" {
                out.push(p);
            }
        }
    }
    out
}

fn flip_byte(path: &Path, at: usize) {
    let mut b = fs::read(path).unwrap();
    b[at] ^= 0x01;
    fs::write(path, b).unwrap();
}

/// CRC-32C (Castagnoli), as the crc32c codec stores it (little endian, after the data).
fn crc32c(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0x82F6_3B78
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn copy_tree(from: &Path, to: &Path) {
    fs::create_dir_all(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let t = to.join(e.file_name());
        if e.path().is_dir() {
            copy_tree(&e.path(), &t);
        } else {
            fs::copy(e.path(), t).unwrap();
        }
    }
}

// ---------------------------------------------------------------- keys

#[derive(Serialize)]
struct RunKeyA {
    version: u32,
    kind: &'static str,
    motor_force_dyne: f64,
    grid: u32,
}

#[derive(Serialize)]
struct RunKeyB {
    grid: f64,
    motor_force_dyne: f64,
    kind: &'static str,
    version: u8,
}

#[test]
fn key_is_stable_across_field_order_and_number_forms() {
    let a = RunKeyA {
        version: 1,
        kind: "run",
        motor_force_dyne: 2.2e-12,
        grid: 64,
    };
    let b = RunKeyB {
        grid: 64.0,
        motor_force_dyne: 2.2e-12,
        kind: "run",
        version: 1,
    };
    assert_eq!(Key::of(&a).unwrap(), Key::of(&b).unwrap());
    // 1 vs 1.0 inside nested JSON; object member order.
    let x = json!({"p": {"a": 1, "b": [1.0, 2]}, "q": -0.0});
    let y = json!({"q": 0, "p": {"b": [1, 2.0], "a": 1.0}});
    assert_eq!(Key::of(&x).unwrap(), Key::of(&y).unwrap());
}

#[test]
fn key_differs_for_different_values() {
    let base = json!({"kind": "run", "dt_s": 5e-6, "grid": 64});
    let k0 = Key::of(&base).unwrap();
    for other in [
        json!({"kind": "run", "dt_s": 5.000000000000001e-6, "grid": 64}),
        json!({"kind": "run", "dt_s": 5e-6, "grid": 65}),
        json!({"kind": "run", "dt_s": 5e-6, "grid": "64"}),
        json!({"kind": "Run", "dt_s": 5e-6, "grid": 64}),
        json!({"kind": "run", "dt_s": 5e-6, "grid": 64, "extra": null}),
        json!({"kind": "run", "dt_s": 5e-6, "grid": [64]}),
        json!({"kind": "run", "dt_s": 5e-6, "grid": 64.5}),
    ] {
        assert_ne!(Key::of(&other).unwrap(), k0, "{other}");
    }
    // Large integers stay exact: 2^53 + 1 differs from 2^53.
    assert_ne!(
        Key::of(&json!(9007199254740993u64)).unwrap(),
        Key::of(&json!(9007199254740992u64)).unwrap()
    );
}

#[test]
fn key_golden_value() {
    // Pins the encoding: if this changes, every stored key changes; bump ENCODING_PREFIX.
    let k = Key::of(&json!({"b": 1.0, "a": [0.1, "x", null, true]})).unwrap();
    assert_eq!(
        whirl::store::canonical_json(&json!({"b": 1.0, "a": [0.1, "x", null, true]})).unwrap(),
        r#"{"a":[0.1,"x",null,true],"b":1}"#
    );
    assert_eq!(
        k,
        Key::of_canonical(r#"{"a":[0.1,"x",null,true],"b":1}"#),
        "key = blake3(prefix ++ canonical text)"
    );
}

// ---------------------------------------------------------------- round trip

#[test]
fn round_trip_is_bit_for_bit() {
    let (_t, store) = store();
    let cp = sample();
    let dir = store.entries_dir().join("cp");
    store.write_checkpoint(&dir, &cp).unwrap();
    let back = read_checkpoint(&dir).unwrap();
    assert_eq!(back.attrs, cp.attrs);
    assert_eq!(back, cp.clone().sorted()); // ArrayData equality is bitwise
    let specials = back.array("specials").unwrap().as_f64().unwrap();
    assert_eq!(specials[4].to_bits(), 0x7ff8_dead_beef_0001);
    assert_eq!(specials[1].to_bits(), (-0.0f64).to_bits());
    assert_eq!(
        back.attrs["time_s"].as_f64().unwrap().to_bits(),
        0.005000000000000001f64.to_bits()
    );
    assert_eq!(back.content_digest(), cp.content_digest());
    let pts = back.array("positions").unwrap().to_vec3().unwrap();
    assert_eq!(pts.len(), 7);
}

#[test]
fn written_bytes_are_stable_and_plain_zarr_v3() {
    let (_t, store) = store();
    let a = store.entries_dir().join("a");
    let b = store.entries_dir().join("b");
    store.write_checkpoint(&a, &sample()).unwrap();
    store.write_checkpoint(&b, &sample()).unwrap();
    let mut files = chunk_files(&a);
    files.push(a.join("positions/zarr.json"));
    // The group metadata differs only in the provenance's date (the two writes may straddle a
    // second) and the attribute digest covering it.
    let group_meta =
        |dir: &Path| support::comparable_group_meta(&fs::read(dir.join("zarr.json")).unwrap());
    assert_eq!(group_meta(&a), group_meta(&b));
    for f in files {
        let rel = f.strip_prefix(&a).unwrap();
        assert_eq!(
            fs::read(&f).unwrap(),
            fs::read(b.join(rel)).unwrap(),
            "{rel:?}"
        );
    }
    let meta = fs::read_to_string(a.join("positions/zarr.json")).unwrap();
    assert!(!meta.contains("_zarrs"), "{meta}");
    assert!(
        meta.contains("\"crc32c\"") && meta.contains("\"little\""),
        "{meta}"
    );
    let group: serde_json::Value =
        serde_json::from_slice(&fs::read(a.join("zarr.json")).unwrap()).unwrap();
    assert_eq!(group["zarr_format"], 3);
    assert_eq!(group["node_type"], "group");
    assert_eq!(group["attributes"]["whirl"]["kind"], "checkpoint");
    assert_eq!(
        group["attributes"]["digests"]["positions"]["shape"],
        json!([7, 3])
    );
}

#[test]
fn bad_input_is_refused_before_writing() {
    let (_t, store) = store();
    let dir = store.entries_dir().join("x");
    let cases = [
        Checkpoint::new(json!([1, 2])),
        Checkpoint::new(json!({"digests": 1})),
        Checkpoint::new(json!({})).with(
            "p",
            ArrayData::F64 {
                shape: vec![2, 3],
                data: vec![0.0; 5],
            },
        ),
        Checkpoint::new(json!({})).with("a/b", ArrayData::f64_1d(vec![1.0])),
        Checkpoint::new(json!({}))
            .with("a", ArrayData::f64_1d(vec![1.0]))
            .with("a", ArrayData::f64_1d(vec![2.0])),
    ];
    for cp in cases {
        let e = store.write_checkpoint(&dir, &cp).unwrap_err();
        assert!(matches!(e, StoreError::BadInput(_)), "{e}");
        assert_eq!(e.exit_code(), 2);
        assert!(!dir.exists());
    }
    assert!(fs::read_dir(store.tmp_dir()).unwrap().next().is_none());
}

// ---------------------------------------------------------------- corruption

#[test]
fn a_flipped_byte_in_any_array_is_detected_by_read_and_verify() {
    let (_t, store) = store();
    let key = Key::of(&json!({"result": 1})).unwrap();
    let entry = store.write_result(&key, &sample()).unwrap();
    let pristine = store.root().join("pristine");
    copy_tree(&entry, &pristine);
    for (name, data) in sample().arrays {
        if data.is_empty() {
            continue;
        }
        for fix_crc in [false, true] {
            fs::remove_dir_all(&entry).unwrap();
            copy_tree(&pristine, &entry);
            let chunk = chunk_files(&entry.join(&name)).pop().unwrap();
            flip_byte(&chunk, 0);
            if fix_crc {
                // Defeat the crc32c so the blake3 digest is what catches it.
                let mut b = fs::read(&chunk).unwrap();
                let n = b.len() - 4;
                let crc = crc32c(&b[..n]);
                b[n..].copy_from_slice(&crc.to_le_bytes());
                fs::write(&chunk, b).unwrap();
            }
            let e = read_checkpoint(&entry).unwrap_err();
            let d = e.damage().expect("a Corrupt error").clone();
            assert_eq!(d.array.as_deref(), Some(name.as_str()), "{e}");
            assert_eq!(d.path, entry);
            if fix_crc {
                assert!(matches!(d.problem, Problem::DigestMismatch { .. }), "{e}");
            } else {
                assert!(matches!(d.problem, Problem::ChunkUnreadable(_)), "{e}");
            }
            let msg = e.to_string();
            assert!(msg.starts_with("entry "), "{msg}");
            assert!(msg.contains(&format!("array `{name}`")), "{msg}");
            assert!(msg.contains("whirl verify"), "{msg}");
            assert!(msg.contains(&entry.display().to_string()), "{msg}");
            assert_eq!(e.exit_code(), 2);

            assert!(matches!(
                store.load_result(&key).unwrap(),
                Lookup::Damaged(_)
            ));
            let report = store.verify().unwrap();
            let damaged: Vec<_> = report.damaged().collect();
            assert_eq!(damaged.len(), 1, "{damaged:?}");
            assert_eq!(damaged[0].array.as_deref(), Some(name.as_str()));
        }
    }
}

#[test]
fn damaged_metadata_is_detected() {
    let (_t, store) = store();
    let dir = store.entries_dir().join("m");
    store.write_checkpoint(&dir, &sample()).unwrap();
    // Change the recorded shape of `positions` in its zarr.json.
    let meta = dir.join("positions/zarr.json");
    let text = fs::read_to_string(&meta).unwrap();
    let changed = text.replacen("7,", "8,", 1);
    assert_ne!(text, changed);
    fs::write(&meta, changed).unwrap();
    let e = read_checkpoint(&dir).unwrap_err();
    let d = e.damage().unwrap();
    assert_eq!(d.array.as_deref(), Some("positions"));
    assert!(matches!(d.problem, Problem::ShapeMismatch { .. }), "{e}");
    // Garbage group metadata.
    fs::write(dir.join("zarr.json"), b"{not json").unwrap();
    let e = read_checkpoint(&dir).unwrap_err();
    assert!(matches!(
        e.damage().unwrap().problem,
        Problem::GroupMetadata(_)
    ));
    // An extra, unlisted array folder.
    let dir2 = store.entries_dir().join("m2");
    store.write_checkpoint(&dir2, &sample()).unwrap();
    copy_tree(&dir2.join("rng"), &dir2.join("intruder"));
    let e = read_checkpoint(&dir2).unwrap_err();
    assert_eq!(e.damage().unwrap().array.as_deref(), Some("intruder"));
    assert!(matches!(
        e.damage().unwrap().problem,
        Problem::ArrayUnlisted
    ));
}

// ---------------------------------------------------------------- torn writes, atomic commit

fn lock(store: &Store, key: &Key) -> whirl::store::StoreLock {
    store.lock(key, &LockOptions::default()).unwrap()
}

fn state(step: u64) -> Checkpoint {
    let x = (step as f64) * 0.1;
    Checkpoint::new(json!({"step": step, "time_s": x})).with(
        "positions",
        ArrayData::vec3(&[[x, x * x, -x], [1.0, 2.0, 3.0]]),
    )
}

#[test]
fn torn_checkpoints_are_reported_and_skipped() {
    let (_t, store) = store();
    let key = Key::of(&json!({"traj": 1})).unwrap();
    let traj = store.trajectory(&key);
    let l = lock(&store, &key);
    let empty = TimeSeries::new::<&str>(&[]).unwrap();
    for s in [0, 100, 200, 300] {
        traj.save(&l, s, &state(s), &empty).unwrap();
    }
    // 300: chunk deleted (torn). 200: zarr.json missing. A leftover in tmp/ too.
    let c300 = traj.checkpoint_dir(300).unwrap();
    fs::remove_file(chunk_files(&c300.join("positions")).pop().unwrap()).unwrap();
    fs::remove_file(traj.checkpoint_dir(200).unwrap().join("zarr.json")).unwrap();
    let leftover = store.tmp_dir().join("12345.1.0.elsewhere");
    copy_tree(&traj.checkpoint_dir(100).unwrap(), &leftover);

    assert_eq!(traj.steps().unwrap(), vec![0, 100, 200, 300]);
    let latest = traj.latest_verified(1000).unwrap();
    let (step, cp) = latest.found.unwrap();
    assert_eq!(step, 100);
    assert_eq!(cp, state(100).sorted());
    assert_eq!(latest.damaged.len(), 2);
    assert_eq!(latest.damaged[0].path, c300);
    assert!(matches!(latest.damaged[0].problem, Problem::ChunkMissing));
    assert!(matches!(
        latest.damaged[1].problem,
        Problem::GroupMetadata(_)
    ));
    assert_eq!(traj.latest_verified(99).unwrap().found.unwrap().0, 0);
    let e = traj.load(300).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "checkpoint {}: array `positions` chunk file missing (torn write or deleted file); \
             it is ignored and counts as missing (recomputed where needed); run `whirl verify` \
             to list every damaged entry",
            c300.display()
        )
    );
    assert!(matches!(traj.load(50), Err(StoreError::NotFound { .. })));

    let report = store.verify().unwrap();
    assert_eq!(report.damaged().count(), 2);
    assert_eq!(report.leftovers, vec![leftover]);
}

#[test]
fn a_failed_write_leaves_no_final_folder() {
    let (_t, store) = store();
    let final_dir = store.entries_dir().join("never");
    // Fails after writing the whole group, before the rename.
    let e = store
        .commit_dir(&final_dir, Replace::Replace, |t| {
            whirl::store::write_group(t, &sample(), "checkpoint")?;
            Err(StoreError::BadInput("injected failure".into()))
        })
        .unwrap_err();
    assert!(e.to_string().contains("injected"));
    assert!(!final_dir.exists());
    assert!(fs::read_dir(store.tmp_dir()).unwrap().next().is_none());

    // A panic midway (a crash): the final folder still does not exist; the leftover stays in tmp/.
    let r = std::panic::catch_unwind(|| {
        let _ = store.commit_dir(&final_dir, Replace::Replace, |t| {
            fs::write(t.join("zarr.json"), b"{").unwrap();
            panic!("crash midway");
        });
    });
    assert!(r.is_err());
    assert!(!final_dir.exists());
    assert_eq!(fs::read_dir(store.tmp_dir()).unwrap().count(), 1);

    // An existing good folder is never damaged by a failed replacement.
    store.write_checkpoint(&final_dir, &state(1)).unwrap();
    let _ = store.commit_dir(&final_dir, Replace::Replace, |_| {
        Err(StoreError::BadInput("injected".into()))
    });
    assert_eq!(read_checkpoint(&final_dir).unwrap(), state(1).sorted());
    // Replacement swaps whole folders.
    store.write_checkpoint(&final_dir, &state(2)).unwrap();
    assert_eq!(read_checkpoint(&final_dir).unwrap(), state(2).sorted());
    // Keep mode keeps the existing one.
    let c = store
        .commit_dir(&final_dir, Replace::Keep, |t| {
            whirl::store::write_group(t, &state(3), "checkpoint")
        })
        .unwrap();
    assert_eq!(c, fsio::Committed::Kept);
    assert_eq!(read_checkpoint(&final_dir).unwrap(), state(2).sorted());
}

// ---------------------------------------------------------------- locks

fn dead_pid() -> u32 {
    let mut child = std::process::Command::new("true").spawn().unwrap();
    let pid = child.id();
    child.wait().unwrap();
    pid
}

fn write_lock(store: &Store, key: &Key, info: &LockInfo) {
    fs::write(store.lock_path(key), serde_json::to_vec(info).unwrap()).unwrap();
}

#[test]
fn second_locker_is_refused_while_first_holds_it() {
    let (_t, store) = store();
    let key = Key::of(&json!({"traj": "locked"})).unwrap();
    let first = lock(&store, &key);
    let e = store.lock(&key, &LockOptions::default()).unwrap_err();
    assert!(matches!(e, StoreError::Locked { .. }), "{e}");
    assert!(e
        .to_string()
        .contains(&format!("pid {}", std::process::id())));
    assert_eq!(e.exit_code(), 1);
    // Even with break_stale: a live holder is never broken.
    let opts = LockOptions {
        break_stale: true,
        ..LockOptions::default()
    };
    assert!(matches!(
        store.lock(&key, &opts),
        Err(StoreError::Locked { .. })
    ));
    assert!(matches!(
        store.lock_status(&key, Duration::from_secs(60)).unwrap(),
        LockStatus::Held(_)
    ));
    first.release().unwrap();
    assert_eq!(
        store.lock_status(&key, Duration::from_secs(60)).unwrap(),
        LockStatus::Free
    );
    let again = lock(&store, &key);
    drop(again);
    assert!(!store.lock_path(&key).exists(), "drop releases");
}

#[test]
fn stale_locks_are_detected_reported_and_broken_only_on_request() {
    let (_t, store) = store();
    let key = Key::of(&json!({"traj": "stale"})).unwrap();
    let mut info = LockInfo::for_this_process();
    info.pid = dead_pid();
    write_lock(&store, &key, &info);

    let status = store.lock_status(&key, Duration::from_secs(600)).unwrap();
    assert_eq!(
        status,
        LockStatus::Stale {
            holder: info.clone(),
            reason: StaleReason::DeadProcess
        }
    );
    let e = store.lock(&key, &LockOptions::default()).unwrap_err();
    assert!(matches!(e, StoreError::StaleLock { .. }), "{e}");
    assert!(e.to_string().contains("no longer exists"), "{e}");
    assert!(store.lock_path(&key).exists(), "not broken silently");

    let opts = LockOptions {
        break_stale: true,
        ..LockOptions::default()
    };
    let l = store.lock(&key, &opts).unwrap();
    assert_eq!(l.broke().unwrap().0, info);
    assert_eq!(l.info().pid, std::process::id());
    drop(l);

    // A live pid but an old heartbeat: stale; another host with a fresh heartbeat: held.
    let mut old = LockInfo::for_this_process();
    old.heartbeat_unix_ms = 0;
    write_lock(&store, &key, &old);
    assert!(matches!(
        store.lock_status(&key, Duration::from_secs(600)).unwrap(),
        LockStatus::Stale {
            reason: StaleReason::HeartbeatTooOld { .. },
            ..
        }
    ));
    // Explicit break with the holder reported.
    assert!(store.break_lock(&key, &old).unwrap());
    let mut remote = LockInfo::for_this_process();
    remote.host = "some-other-node".into();
    remote.pid = dead_pid();
    write_lock(&store, &key, &remote);
    assert!(matches!(
        store.lock_status(&key, Duration::from_secs(600)).unwrap(),
        LockStatus::Held(_)
    ));
    // Breaking with a stale view of the holder does nothing.
    assert!(!store.break_lock(&key, &old).unwrap());
    assert!(store.lock_path(&key).exists());
}

#[test]
fn a_broken_lock_is_noticed_by_its_holder() {
    let (_t, store) = store();
    let key = Key::of(&json!({"traj": "lost"})).unwrap();
    let mut l = lock(&store, &key);
    l.heartbeat().unwrap();
    assert!(store.break_lock(&key, &l.info().clone()).unwrap());
    let other = lock(&store, &key);
    assert!(matches!(l.heartbeat(), Err(StoreError::LockLost { .. })));
    let traj = store.trajectory(&key);
    let empty = TimeSeries::new::<&str>(&[]).unwrap();
    assert!(matches!(
        traj.save(&l, 0, &state(0), &empty),
        Err(StoreError::LockLost { .. })
    ));
    drop(l); // must not remove the other holder's lock
    assert!(store.lock_path(&key).exists());
    other.release().unwrap();
}

// ---------------------------------------------------------------- time series, resume

const NAMES: [&str; 2] = ["motor_angle", "tip_x"];

/// A deterministic stand-in for the physics: the state and diagnostics at each step.
fn diag(step: u64) -> (f64, [f64; 2]) {
    let t = step as f64 * 5e-6;
    (t, [(step as f64 * 0.37).sin(), (step as f64).sqrt() * 1e-3])
}

/// Runs from `from` (exclusive) to `to` (inclusive), saving every `every` steps.
fn run(traj: &whirl::store::Trajectory, l: &whirl::store::StoreLock, from: Option<u64>, to: u64) {
    let every = 10;
    let mut pending = TimeSeries::new(&NAMES).unwrap();
    let start = from.map_or(0, |f| f + 1);
    for s in start..=to {
        let (t, v) = diag(s);
        pending.push(s, t, &v).unwrap();
        if s % every == 0 {
            traj.save(l, s, &state(s), &pending).unwrap();
            pending.clear();
        }
    }
}

fn straight(to: u64) -> TimeSeries {
    let mut ts = TimeSeries::new(&NAMES).unwrap();
    for s in 0..=to {
        let (t, v) = diag(s);
        ts.push(s, t, &v).unwrap();
    }
    ts
}

#[test]
fn resumed_series_equals_a_straight_one() {
    let (_t, store) = store();

    // Uninterrupted run to step 50.
    let ka = Key::of(&json!({"traj": "straight"})).unwrap();
    let a = store.trajectory(&ka);
    let la = lock(&store, &ka);
    run(&a, &la, None, 50);
    assert_eq!(a.series(None).unwrap(), straight(50));
    assert_eq!(a.steps().unwrap(), vec![0, 10, 20, 30, 40, 50]);

    // Interrupted run: to 30, then a crash after writing the segment for 40 but not its
    // checkpoint; then checkpoint 30 is found damaged.
    let kb = Key::of(&json!({"traj": "crashed"})).unwrap();
    let b = store.trajectory(&kb);
    let lb = lock(&store, &kb);
    run(&b, &lb, None, 37);
    let mut partial = TimeSeries::new(&NAMES).unwrap();
    for s in 31..=40 {
        let (t, v) = diag(s);
        partial.push(s, t, &v).unwrap();
    }
    let seg = b.series_dir().join("000000000040");
    copy_tree(&a.series_dir().join("000000000040"), &seg); // as if committed before the crash
    let c30 = b.checkpoint_dir(30).unwrap();
    flip_byte(&chunk_files(&c30.join("positions")).pop().unwrap(), 3);
    drop(lb);

    let lb = lock(&store, &kb);
    let r = b.resume(&lb, 50).unwrap();
    let (from, cp) = r.from.unwrap();
    assert_eq!(from, 20);
    assert_eq!(cp, state(20).sorted());
    assert_eq!(r.series.unwrap(), straight(20));
    assert_eq!(r.damaged.len(), 1);
    assert_eq!(r.damaged[0].path, c30);
    assert!(
        r.removed.contains(&c30) && r.removed.contains(&seg),
        "{:?}",
        r.removed
    );
    assert_eq!(b.series_end().unwrap(), Some(20));
    run(&b, &lb, Some(20), 50);

    assert_eq!(b.series(None).unwrap(), a.series(None).unwrap());
    for s in a.steps().unwrap() {
        assert_eq!(b.load(s).unwrap(), a.load(s).unwrap());
    }
    assert_eq!(b.steps().unwrap(), a.steps().unwrap());
    assert!(store.verify().unwrap().is_clean());

    // Asking for a step inside the trajectory removes nothing.
    let r = b.resume(&lb, 25).unwrap();
    assert_eq!(r.from.unwrap().0, 20);
    assert!(r.removed.is_empty());
    assert_eq!(b.steps().unwrap(), a.steps().unwrap());
    assert_eq!(b.series(Some(25)).unwrap(), straight(25));
}

#[test]
fn cut_back_inside_a_segment_splits_it_and_survives_interruption() {
    let (_t, store) = store();
    let key = Key::of(&json!({"traj": "split"})).unwrap();
    let traj = store.trajectory(&key);
    let l = lock(&store, &key);
    run(&traj, &l, None, 40);

    // An interrupted split: the rows up to 25 committed as segment 25, old segment 30 not yet
    // removed. The overlapping leftover is skipped.
    let old30 = store.root().join("old30");
    copy_tree(&traj.series_dir().join("000000000030"), &old30);
    traj.truncate_after(&l, Some(25)).unwrap();
    assert_eq!(traj.series(None).unwrap(), straight(25));
    assert_eq!(traj.steps().unwrap(), vec![0, 10, 20]);
    copy_tree(&old30, &traj.series_dir().join("000000000030"));
    assert_eq!(traj.series(None).unwrap(), straight(25));
    assert_eq!(traj.series_end().unwrap(), Some(25));

    // Continue from 25 (as from a checkpoint at 25): the leftover stays skipped.
    traj.save(&l, 25, &state(25), &TimeSeries::new(&NAMES).unwrap())
        .unwrap();
    run(&traj, &l, Some(25), 50);
    assert_eq!(traj.series(None).unwrap(), straight(50));
    assert_eq!(traj.series(Some(33)).unwrap(), straight(33));
    // A cut-back removes the leftover as well.
    traj.truncate_after(&l, Some(25)).unwrap();
    assert_eq!(traj.series(None).unwrap(), straight(25));
    assert!(!traj.series_dir().join("000000000030").exists());
    // Cutting back to nothing empties the trajectory.
    traj.truncate_after(&l, None).unwrap();
    assert!(traj.steps().unwrap().is_empty());
    assert!(traj.series(None).unwrap().is_empty());
}

#[test]
fn a_missing_segment_is_a_reported_gap() {
    let (_t, store) = store();
    let key = Key::of(&json!({"traj": "gap"})).unwrap();
    let traj = store.trajectory(&key);
    let l = lock(&store, &key);
    run(&traj, &l, None, 30);
    fs::remove_dir_all(traj.series_dir().join("000000000020")).unwrap();
    let e = traj.series(None).unwrap_err();
    assert!(e.to_string().contains("segment is missing"), "{e}");
    assert_eq!(traj.series(Some(10)).unwrap(), straight(10));
    assert!(!store.verify().unwrap().is_clean());
    // Resume falls back to the last checkpoint the series reaches.
    let r = traj.resume(&l, 30).unwrap();
    assert_eq!(r.from.unwrap().0, 10);
    run(&traj, &l, Some(10), 30);
    assert_eq!(traj.series(None).unwrap(), straight(30));
}

#[test]
fn time_series_rules() {
    let mut ts = TimeSeries::new(&NAMES).unwrap();
    ts.push(1, 0.1, &[1.0, 2.0]).unwrap();
    assert!(ts.push(1, 0.2, &[1.0, 2.0]).is_err());
    assert!(ts.push(2, 0.2, &[1.0]).is_err());
    assert!(TimeSeries::new(&["step"]).is_err());
    assert!(TimeSeries::new(&["a", "a"]).is_err());
    assert!(TimeSeries::new(&["a/b"]).is_err());
    assert_eq!(ts.column("tip_x").unwrap(), &[2.0]);
}

// ---------------------------------------------------------------- gc, store folder

#[test]
fn gc_keeps_what_is_kept() {
    let (_t, store) = store();
    let keep_r = Key::of(&json!({"r": "keep"})).unwrap();
    let drop_r = Key::of(&json!({"r": "drop"})).unwrap();
    let keep_t = Key::of(&json!({"t": "keep"})).unwrap();
    let drop_t = Key::of(&json!({"t": "drop"})).unwrap();
    let busy = Key::of(&json!({"t": "busy"})).unwrap();
    store.write_result(&keep_r, &state(1)).unwrap();
    store.write_result(&drop_r, &state(2)).unwrap();
    for k in [&keep_t, &drop_t, &busy] {
        let l = lock(&store, k);
        run(&store.trajectory(k), &l, None, 20);
    }
    let busy_lock = lock(&store, &busy);
    // Leftovers: one of a dead process on this host, one of our own (live) process.
    let host = whirl::store::host::hostname();
    let dead_tmp = store.tmp_dir().join(format!("{}.1.0.{host}", dead_pid()));
    fs::create_dir_all(dead_tmp.join("x")).unwrap();
    let live_tmp = store.tmp_dir().join(fsio::unique_name());
    fs::create_dir_all(&live_tmp).unwrap();
    // A stale lock of an entry that no longer exists.
    let ghost = Key::of(&json!({"ghost": 1})).unwrap();
    let mut info = LockInfo::for_this_process();
    info.pid = dead_pid();
    write_lock(&store, &ghost, &info);

    let keep: HashSet<Key> = [keep_r.clone(), keep_t.clone()].into_iter().collect();
    let dry = store
        .gc_with(
            &keep,
            &GcOptions {
                dry_run: true,
                ..GcOptions::default()
            },
        )
        .unwrap();
    assert_eq!(dry.removed.len(), 2);
    assert!(store.entry_dir(&drop_r).exists(), "dry run removes nothing");

    let report = whirl::store::gc(&store, &keep).unwrap();
    let removed: HashSet<Key> = report.removed.iter().map(|(k, _)| k.clone()).collect();
    assert_eq!(
        removed,
        [drop_r.clone(), drop_t.clone()].into_iter().collect()
    );
    assert!(report.bytes_freed > 0);
    assert_eq!(report.in_use, vec![busy.clone()]);
    assert_eq!(report.removed_tmp, vec![dead_tmp.clone()]);
    assert_eq!(report.removed_locks, vec![store.lock_path(&ghost)]);
    assert!(live_tmp.exists() && !dead_tmp.exists());
    assert!(!store.entry_dir(&drop_r).exists() && !store.entry_dir(&drop_t).exists());
    assert!(store.entry_dir(&busy).exists());
    assert_eq!(
        store.load_result(&keep_r).unwrap(),
        Lookup::Found(state(1).sorted())
    );
    assert_eq!(store.load_result(&drop_r).unwrap(), Lookup::Missing);
    assert_eq!(
        store.trajectory(&keep_t).series(None).unwrap(),
        straight(20)
    );
    let mut keys = vec![keep_r, keep_t, busy];
    keys.sort();
    assert_eq!(store.keys().unwrap(), keys);
    assert!(store.verify().unwrap().is_clean());
    drop(busy_lock);
}

#[test]
fn a_non_store_folder_is_refused() {
    let t = TempDir::new().unwrap();
    fs::write(t.path().join("Cargo.toml"), b"[package]").unwrap();
    let e = Store::open(t.path()).unwrap_err();
    assert!(matches!(e, StoreError::NotAStore { .. }), "{e}");
    assert_eq!(e.exit_code(), 2);
    assert!(Store::open_existing(t.path().join("nothing")).is_err());
    let s = Store::open(t.path().join("new")).unwrap();
    assert_eq!(Store::open_existing(s.root()).unwrap(), s);
    assert_eq!(Store::open(s.root()).unwrap(), s);
}

// ---------------------------------------------------------------- zarr-python

#[test]
fn zarr_python_reads_a_checkpoint() {
    // blake3 too, so that the script rechecks every array's digest.
    if !support::python_has(
        "zarr, numpy, blake3",
        "store: zarr-python reads a checkpoint (tests/python/read_checkpoint.py)",
        support::Skip::WholeTest,
    ) {
        return;
    }
    let (_t, store) = store();
    let dir = store.entries_dir().join("py");
    store.write_checkpoint(&dir, &sample()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_checkpoint.py");
    let out = std::process::Command::new("python3")
        .arg(script)
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "stdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("ok:") && !stdout.contains("not rechecked"),
        "{stdout}"
    );
}

#[test]
fn a_result_never_replaces_a_trajectory() {
    let (_t, store) = store();
    let key = Key::of(&json!({"t": 1})).unwrap();
    let l = lock(&store, &key);
    store
        .trajectory(&key)
        .save(&l, 0, &state(0), &TimeSeries::default())
        .unwrap();
    let e = store.write_result(&key, &state(1)).unwrap_err();
    assert!(matches!(e, StoreError::BadInput(_)), "{e}");
    assert!(matches!(
        store.load_result(&key),
        Err(StoreError::BadInput(_))
    ));
    assert_eq!(store.trajectory(&key).load(0).unwrap(), state(0).sorted());
    assert_eq!(
        store.entry_kind(&key).unwrap(),
        Some(whirl::store::EntryKind::Trajectory)
    );
}

// ---------------------------------------------------------------- a real crash

const CRASH_ENV: &str = "WHIRL_STORE_CRASH_CHILD";

/// The writer of the crash test: like a runner, takes the lock of the `{"crash": 1}` trajectory
/// in the store at `root` (breaking the previous, killed writer's), resumes after its latest
/// checkpoint and saves a checkpoint (with a large array, so that a kill can land inside a
/// write) and its one-sample series segment at every step, up to step `last` (forever without).
fn crash_writer(root: &Path, last: Option<u64>) {
    let store = Store::open(root).unwrap();
    let key = Key::of(&json!({"crash": 1})).unwrap();
    let traj = store.trajectory(&key);
    let opts = LockOptions {
        break_stale: true,
        ..LockOptions::default()
    };
    let l = store.lock(&key, &opts).unwrap();
    let start = traj
        .resume(&l, u64::MAX)
        .unwrap()
        .from
        .map_or(0, |(s, _)| s + 1);
    let big: Vec<[f64; 3]> = (0..5_000).map(|i| [i as f64, 0.5, -1.0]).collect();
    let mut pending = TimeSeries::new(&NAMES).unwrap();
    for s in (start..).take_while(|&s| last.is_none_or(|last| s <= last)) {
        let (t, v) = diag(s);
        pending.push(s, t, &v).unwrap();
        let cp = state(s).with("big", ArrayData::vec3(&big));
        traj.save(&l, s, &cp, &pending).unwrap();
        pending.clear();
    }
}

/// Run as a child process by `a_killed_writer_leaves_only_complete_checkpoints` (with
/// `WHIRL_STORE_CRASH_CHILD` naming the store), writes checkpoints forever. Run as an ordinary
/// test, it checks the writer that the crash test relies on: two writers in turn, the second
/// resuming after the first's last checkpoint, leave every step's checkpoint and the series of
/// an uninterrupted writer.
#[test]
fn crash_child_writer() {
    if let Ok(root) = std::env::var(CRASH_ENV) {
        crash_writer(Path::new(&root), None);
        return;
    }
    let (_t, store) = store();
    crash_writer(store.root(), Some(2));
    crash_writer(store.root(), Some(4));
    let traj = store.trajectory(&Key::of(&json!({"crash": 1})).unwrap());
    assert_eq!(traj.steps().unwrap(), vec![0, 1, 2, 3, 4]);
    assert_eq!(traj.series(None).unwrap(), straight(4));
    let big = traj.load(4).unwrap();
    assert_eq!(big.array("big").unwrap().len(), 5_000 * 3);
    assert!(store.verify().unwrap().is_clean());
}

#[test]
fn a_killed_writer_leaves_only_complete_checkpoints() {
    let (_t, store) = store();
    let key = Key::of(&json!({"crash": 1})).unwrap();
    let traj = store.trajectory(&key);
    let exe = std::env::current_exe().unwrap();
    for (round, wait_ms) in [0u64, 37, 91].into_iter().enumerate() {
        let mut child = std::process::Command::new(&exe)
            .args(["crash_child_writer", "--exact", "--test-threads=1"])
            .env(CRASH_ENV, store.root())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        // Wait until the child has committed a checkpoint beyond the previous round's, then a
        // little more, so the kill lands at an arbitrary point of a write.
        let before = traj.steps().unwrap().last().copied();
        let t0 = std::time::Instant::now();
        while traj.steps().unwrap().last().copied() <= before.map(|b| b + 1) {
            assert!(
                t0.elapsed() < Duration::from_secs(60),
                "the child writes nothing"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        std::thread::sleep(Duration::from_millis(wait_ms));
        child.kill().unwrap(); // SIGKILL: a crash at an arbitrary point
        child.wait().unwrap();

        // The dead writer's lock is detected as stale.
        let status = store.lock_status(&key, Duration::from_secs(600)).unwrap();
        assert!(
            matches!(
                status,
                LockStatus::Stale {
                    reason: StaleReason::DeadProcess,
                    ..
                } | LockStatus::Free
            ),
            "{status:?}"
        );
        // Every checkpoint and segment present is complete; resume picks the latest.
        let report = store.verify().unwrap();
        assert!(
            report.is_clean(),
            "round {round}: {:?}",
            report.damaged().collect::<Vec<_>>()
        );
        let steps = traj.steps().unwrap();
        assert!(!steps.is_empty(), "round {round}: no checkpoint");
        let opts = LockOptions {
            break_stale: true,
            ..LockOptions::default()
        };
        let l = store.lock(&key, &opts).unwrap();
        let r = traj.resume(&l, u64::MAX).unwrap();
        let (from, _) = r.from.unwrap();
        assert!(r.damaged.is_empty());
        assert_eq!(from, *steps.last().unwrap());
        assert_eq!(traj.series(None).unwrap(), straight(from));
        drop(l);
    }
    // Leftovers of the dead writers are abandoned, and gc removes them.
    eprintln!(
        "leftovers of killed writers: {}",
        fs::read_dir(store.tmp_dir()).unwrap().count()
    );
    let keep: HashSet<Key> = [key].into_iter().collect();
    store.gc(&keep).unwrap();
    assert!(fs::read_dir(store.tmp_dir()).unwrap().next().is_none());
}

// ---------------------------------------------------------------- attribute digests

/// Rewrites the attributes of the group at `dir` with `edit` (as a hand edit of its zarr.json).
fn edit_group_attrs(
    dir: &Path,
    edit: impl FnOnce(&mut serde_json::Map<String, serde_json::Value>),
) {
    let meta = dir.join("zarr.json");
    let mut v: serde_json::Value = serde_json::from_slice(&fs::read(&meta).unwrap()).unwrap();
    edit(v["attributes"].as_object_mut().unwrap());
    fs::write(&meta, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
}

#[test]
fn an_edited_attribute_of_any_group_is_detected_by_read_and_verify() {
    let (_t, store) = store();
    let key = Key::of(&json!({"traj": "attrs"})).unwrap();
    let traj = store.trajectory(&key);
    let l = lock(&store, &key);
    run(&traj, &l, None, 20);
    drop(l);
    let result = Key::of(&json!({"result": "attrs"})).unwrap();
    store.write_result(&result, &sample()).unwrap();
    let groups: Vec<(&str, PathBuf, &str, serde_json::Value)> = vec![
        (
            "a result's value",
            store.entry_dir(&result),
            "time_s",
            json!(0.006),
        ),
        (
            "a result's nested value",
            store.entry_dir(&result),
            "key",
            json!({"grid": 65}),
        ),
        (
            "a checkpoint's time",
            traj.checkpoint_dir(10).unwrap(),
            "time_s",
            json!(7.0),
        ),
        (
            "a checkpoint's new attribute",
            traj.checkpoint_dir(10).unwrap(),
            "scene",
            json!({}),
        ),
        (
            "a segment's bounds",
            traj.series_dir().join("000000000020"),
            "columns",
            json!(["tip_x", "motor_angle"]),
        ),
        ("the trajectory root", traj.dir(), "note", json!("edited")),
        (
            "the checkpoints group",
            traj.checkpoints_dir(),
            "note",
            json!(1),
        ),
        ("the series group", traj.series_dir(), "note", json!(1)),
    ];
    for (what, dir, name, value) in groups {
        let saved = fs::read(dir.join("zarr.json")).unwrap();
        edit_group_attrs(&dir, |a| {
            a.insert(name.to_string(), value.clone());
        });
        let e = whirl::store::checkpoint::read_header(&dir).unwrap_err();
        assert_eq!(e.exit_code(), 2, "{what}: {e}");
        assert!(
            e.to_string().contains(&dir.display().to_string()),
            "{what}: {e}"
        );
        assert!(e.to_string().contains("attribute"), "{what}: {e}");
        let report = store.verify().unwrap();
        let damaged: Vec<_> = report.damaged().collect();
        assert!(
            damaged.iter().any(|d| d.path == dir),
            "{what}: verify names {}: {damaged:?}",
            dir.display()
        );
        fs::write(dir.join("zarr.json"), saved).unwrap();
        assert!(store.verify().unwrap().is_clean(), "{what}: restored");
    }
    // The edit of a value the caller reads back: a checkpoint and a result are not loaded.
    edit_group_attrs(&traj.checkpoint_dir(20).unwrap(), |a| {
        a.insert("time_s".into(), json!(99.0));
    });
    assert!(matches!(traj.load(20), Err(StoreError::Corrupt(_))));
    edit_group_attrs(&store.entry_dir(&result), |a| {
        a.insert("step".into(), json!(1001));
    });
    assert!(matches!(
        store.load_result(&result).unwrap(),
        Lookup::Damaged(_)
    ));
}

#[test]
fn a_store_of_the_format_before_attribute_digests_is_refused_with_what_to_do() {
    let (_t, store) = store();
    let marker = store.root().join("store.json");
    fs::write(&marker, br#"{"whirl_store_format": 1}"#).unwrap();
    for e in [
        Store::open(store.root()).unwrap_err(),
        Store::open_existing(store.root()).unwrap_err(),
    ] {
        assert_eq!(e.exit_code(), 2, "{e}");
        let msg = e.to_string();
        assert!(msg.contains("format 1") && msg.contains("--store"), "{msg}");
    }
}

// ---------------------------------------------------------------- provenance

/// The commit of every group of the entry of `key`, by folder relative to the entry (`/` for its
/// root), sorted.
fn commits(store: &Store, key: &Key) -> Vec<(String, String)> {
    let root = store.entry_dir(key);
    let mut out: Vec<(String, String)> = store
        .provenance(key)
        .unwrap()
        .into_iter()
        .map(|(dir, p)| {
            let rel = dir.strip_prefix(&root).unwrap().display().to_string();
            let p = p.unwrap_or_else(|| panic!("{}: no provenance", dir.display()));
            (format!("/{rel}"), p.commit)
        })
        .collect();
    out.sort();
    out
}

#[test]
fn every_group_records_the_build_and_process_that_wrote_it() {
    let (_t, store) = store();
    let key = Key::of(&json!({"traj": "provenance"})).unwrap();
    let traj = store.trajectory(&key);
    let l = lock(&store, &key);
    run(&traj, &l, None, 20);
    let result = Key::of(&json!({"result": "provenance"})).unwrap();
    store.write_result(&result, &sample()).unwrap();
    let mut groups = store.provenance(&key).unwrap();
    // The root, checkpoints/, series/, the checkpoints at 0, 10, 20 and their segments.
    assert_eq!(groups.len(), 9, "{groups:?}");
    groups.extend(store.provenance(&result).unwrap());
    assert_eq!(groups.len(), 10);
    let args: Vec<String> = std::env::args().collect();
    for (dir, p) in &groups {
        let p = p
            .as_ref()
            .unwrap_or_else(|| panic!("{}: no provenance", dir.display()));
        assert_eq!(p.version, env!("CARGO_PKG_VERSION"), "{}", dir.display());
        assert_eq!(p.commit, whirl::store::provenance::COMMIT);
        assert_eq!(p.tree, whirl::store::provenance::TREE);
        assert_eq!(p.command, args);
        assert_eq!(p.threads, None, "a library caller declares no threads");
        assert!(!p.host.is_empty());
        let d = p.date.as_bytes();
        assert!(
            p.date.len() == 20 && p.date.starts_with("20") && d[10] == b'T' && d[19] == b'Z',
            "{}",
            p.date
        );
    }
    // Covered by the attribute digest: an edited provenance is damage, found by read and verify.
    let c10 = traj.checkpoint_dir(10).unwrap();
    let saved = fs::read(c10.join("zarr.json")).unwrap();
    edit_group_attrs(&c10, |a| {
        a["whirl"]["provenance"]["commit"] = json!("0".repeat(40));
    });
    let e = whirl::store::checkpoint::read_header(&c10).unwrap_err();
    assert_eq!(e.exit_code(), 2, "{e}");
    assert!(matches!(traj.load(10), Err(StoreError::Corrupt(_))));
    assert!(store.verify().unwrap().damaged().any(|d| d.path == c10));
    fs::write(c10.join("zarr.json"), saved).unwrap();
    // Outside the content digest: the same arrays written by another build have the same one.
    let cp = traj.load(10).unwrap();
    support::rewrite_provenance(&c10, &|p| {
        p.insert("commit".into(), json!("1".repeat(40)));
    });
    assert!(store.verify().unwrap().is_clean());
    assert_eq!(traj.load(10).unwrap().content_digest(), cp.content_digest());
    assert_eq!(traj.load(10).unwrap(), cp);
}

#[test]
fn a_run_resumed_by_another_build_keeps_the_provenance_of_each_group() {
    let (_t, store) = store();
    let key = Key::of(&json!({"traj": "two builds"})).unwrap();
    let traj = store.trajectory(&key);
    let l = lock(&store, &key);
    run(&traj, &l, None, 20);
    // As an older build would have written them.
    let older = "0123456789abcdef".repeat(3)[..40].to_string();
    for (dir, _) in store.provenance(&key).unwrap() {
        support::rewrite_provenance(&dir, &|p| {
            p.insert("commit".into(), json!(older));
            p.insert("date".into(), json!("2020-01-01T00:00:00Z"));
        });
    }
    assert!(store.verify().unwrap().is_clean());
    // This build resumes it from step 20 and runs it to 40.
    let resume = traj.resume(&l, 40).unwrap();
    assert_eq!(resume.from.map(|(s, _)| s), Some(20));
    assert!(resume.removed.is_empty() && resume.damaged.is_empty());
    run(&traj, &l, Some(20), 40);
    let this = whirl::store::provenance::COMMIT.to_string();
    let mut want: Vec<(String, String)> = [
        "/",
        "/checkpoints",
        "/checkpoints/000000000000",
        "/checkpoints/000000000010",
        "/checkpoints/000000000020",
        "/series",
        "/series/000000000000",
        "/series/000000000010",
        "/series/000000000020",
    ]
    .iter()
    .map(|g| (g.to_string(), older.clone()))
    .collect();
    for g in [
        "/checkpoints/000000000030",
        "/checkpoints/000000000040",
        "/series/000000000030",
        "/series/000000000040",
    ] {
        want.push((g.to_string(), this.clone()));
    }
    want.sort();
    let got = commits(&store, &key);
    assert_eq!(got, want);
    // The tally names both builds, the older first.
    let records: Vec<_> = store
        .provenance(&key)
        .unwrap()
        .into_iter()
        .map(|(_, p)| p)
        .collect();
    let tally = whirl::store::provenance::tally(&records);
    let builds: Vec<(String, usize)> = tally
        .iter()
        .map(|t| (t.build.as_ref().unwrap().commit.clone(), t.groups))
        .collect();
    assert_eq!(builds, [(older, 9), (this, 4)]);
}

#[test]
fn the_recorded_commit_is_that_of_the_checkout_built() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(root)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let top = git(&["rev-parse", "--show-toplevel"]).map(PathBuf::from);
    let checkout = top.is_some_and(|t| t.canonicalize().ok() == root.canonicalize().ok());
    let (commit, tree) = (
        whirl::store::provenance::COMMIT,
        whirl::store::provenance::TREE,
    );
    if !checkout {
        // Built from a tarball, or without git: nothing is claimed.
        assert_eq!((commit, tree), ("unknown", "unknown"));
        return;
    }
    // The build script reruns when HEAD moves, so the test binary was built from HEAD.
    assert_eq!(Some(commit.to_string()), git(&["rev-parse", "HEAD"]));
    let status = git(&[
        "status",
        "--porcelain",
        "--",
        "src",
        "build.rs",
        "Cargo.toml",
        "Cargo.lock",
    ])
    .unwrap();
    assert_eq!(
        tree,
        if status.is_empty() {
            "clean"
        } else {
            "modified"
        },
        "{status}"
    );
}

// ---------------------------------------------------------------- leftovers and gc

#[test]
fn a_killed_writers_leftover_in_tmp_is_removed_when_the_store_is_next_opened() {
    let (_t, store) = store();
    let ours = fsio::unique_name();
    let (_, host) = fsio::parse_owner(&ours).unwrap();
    let dead = store.tmp_dir().join(format!("{}.1.0.{host}", dead_pid()));
    let live = store.tmp_dir().join(ours);
    let elsewhere = store.tmp_dir().join("12345.1.0.elsewhere");
    for dir in [&dead, &live, &elsewhere] {
        fs::create_dir_all(dir.join("positions")).unwrap();
        fs::write(dir.join("zarr.json"), b"{}").unwrap();
    }
    Store::open(store.root()).unwrap();
    assert!(!dead.exists(), "a dead writer's leftover is removed");
    assert!(live.exists(), "a live writer's folder is left alone");
    assert!(elsewhere.exists(), "another host's folder waits for gc");
}

#[test]
fn gc_leaves_alone_what_a_live_locks_run_reads() {
    let (_t, store) = store();
    let [read, other, running] =
        ["read", "other", "running"].map(|n| Key::of(&json!({ "n": n })).unwrap());
    store.write_result(&read, &sample()).unwrap();
    store.write_result(&other, &sample()).unwrap();
    let l = store
        .lock_reading(
            &running,
            &LockOptions::default(),
            std::slice::from_ref(&read),
        )
        .unwrap();
    let report = store.gc(&HashSet::new()).unwrap();
    assert!(store.entry_dir(&read).exists(), "{report:?}");
    assert!(report.in_use.contains(&read));
    assert!(!store.entry_dir(&other).exists());
    l.release().unwrap();
    store.gc(&HashSet::new()).unwrap();
    assert!(
        !store.entry_dir(&read).exists(),
        "collected once the run is over"
    );
}

#[test]
fn gc_prints_a_readable_report() {
    let (t, store) = store();
    let orphan = Key::of(&json!({"orphan": 1})).unwrap();
    store.write_result(&orphan, &sample()).unwrap();
    let study = t.path().join("lattice.toml");
    fs::write(
        &study,
        "version = 1\nname = \"l\"\n[[stage]]\nid = \"filament\"\nkind = \"lattice\"\n",
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_whirl"))
        .arg("--store")
        .arg(store.root())
        .args(["gc", study.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains(&format!("removed entry {orphan}")), "{text}");
    assert!(text.contains("whirl gc: removed 1 entries"), "{text}");
    assert!(!text.contains("GcReport") && !text.contains('{'), "{text}");
}
