//! `whirl export`: a run stage's checkpoints as VTK XML files that ParaView opens and plays as
//! an animation. Only reads the store.
//!
//! For every branch (node) of a run stage, and every checkpoint its trajectory holds up to the
//! node's own last step, the export folder (one subfolder per branch when the stage is swept)
//! gets:
//!
//! - `filament_<step:012>.vtp`: VTK XML PolyData, the IB points of the lattice and its links as
//!   two-point lines (the link table of [`crate::physics::lattice::Lattice::build`], in its order);
//! - `markers_<step:012>.vtp`, when the scene has fluid markers: the markers as vertices;
//! - `filament.pvd` (and `markers.pvd`): VTK collections listing those files with their simulated
//!   time in seconds as the `timestep` attribute. Open the `.pvd` in ParaView.
//!
//! Positions are in **nanometres** (the store keeps cm); forces in dyne. Every `.vtp` says so in
//! its `units` field array and in a comment at its top. Arrays are appended raw binary
//! (little-endian, UInt64 block headers), so values are bit for bit those computed from the
//! checkpoint (positions: the checkpoint's cm divided by [`crate::physics::units::CM_PER_NM`]).
//!
//! The arrays of `filament_*.vtp`:
//!
//! | where     | name                 | type     | unit  | what |
//! |-----------|----------------------|----------|-------|------|
//! | Points    | `position_nm`        | Float64x3| nm    | IB point positions X in the box |
//! | PointData | `layer`              | UInt8    | -     | 0 outer layer, 1 inner layer |
//! | PointData | `subunit`            | Int32    | -     | subunit number n along the filament (0 at the base) |
//! | PointData | `motor`              | UInt8    | -     | 1 for the motor part (n < motor_subunits, both layers) |
//! | PointData | `elastic_force_dyne` | Float64x3| dyne  | F_e (4.4): links under the scene's spring law and the axis springs ([`Model::elastic_force`]) |
//! | PointData | `force_dyne`         | Float64x3| dyne  | F = F_e + F_mot (4.8), what a step spreads ([`Model::total_force`]) |
//! | CellData  | `strain`             | Float64  | -     | (L - L0) / L0 of each link |
//! | CellData  | `inter_layer`        | UInt8    | -     | 0 in-layer link, 1 inter-layer link |
//! | CellData  | `offset`             | Int32    | -     | subunit offset: 1, 5, 6, 11 in a layer; -11..11 between layers (0 is P-P0) |
//! | FieldData | `TimeValue`          | Float64  | s     | simulated time (ParaView's name for it) |
//! | FieldData | `step`               | Int64    | -     | the step |
//! | FieldData | `elastic_energy_erg` | Float64  | erg   | elastic energy (4.6) with the axis springs |
//! | FieldData | `motor_angle_rad`    | Float64  | rad   | the unwrapped motor angle |
//! | FieldData | `units`              | String   | -     | `position_nm: nm`, `force: dyne`, `TimeValue: s`, ... |
//!
//! `markers_*.vtp` has the marker positions (`position_nm`, nm) as Points with one vertex cell
//! each, and the same `TimeValue`, `step` and `units` field arrays.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::output::report::StudyView;
use crate::physics::lattice::{Layer, LinkKind};
use crate::physics::model::{Model, State};
use crate::physics::units::to_nm;
use crate::workflow::study::{Study, Task};
use crate::Error;

/// What was written for one branch (node) of the stage.
#[derive(Debug, Clone, PartialEq)]
pub struct BranchExport {
    /// The node, e.g. `after[bend_per_nm=0.002]`.
    pub node: String,
    /// Its folder.
    pub dir: PathBuf,
    /// The filament collection, `filament.pvd`.
    pub filament_pvd: PathBuf,
    /// The markers collection, `markers.pvd`, when the scene has markers.
    pub markers_pvd: Option<PathBuf>,
    /// The steps exported, ascending.
    pub steps: Vec<u64>,
}

/// Exports every checkpoint of every branch of run stage `stage` into folder `out`, one
/// subfolder per branch when there are several (named by the branch's sweep values, see
/// [`branch_folder`]). An input error (exit code 2) names the stage and what to do when the
/// stage does not exist, is not a run stage, or is not done, before anything is written; `out`
/// must lie outside the store.
pub fn export_vtk(view: &StudyView, stage: &str, out: &Path) -> Result<Vec<BranchExport>, Error> {
    let nodes = run_stage_nodes(view.study, stage, "whirl export")?;
    let mut ends = Vec::with_capacity(nodes.len());
    for &i in &nodes {
        match (view.done_key(i), view.run_end(i)) {
            (Some(_), Some(end)) => ends.push(end),
            _ => {
                return Err(Error::Input(format!(
                    "cannot export stage `{stage}`: {}",
                    view.missing(i)
                )))
            }
        }
    }
    check_outside_store(view.store.root(), out)?;
    let folders = branch_folders(view, &nodes);
    nodes
        .iter()
        .zip(ends)
        .zip(folders)
        .map(|((&i, end), sub)| {
            let dir = match sub {
                Some(s) => out.join(s),
                None => out.to_path_buf(),
            };
            export_node(view, i, end, &dir)
        })
        .collect()
}

/// The nodes of run stage `stage` of `study`: an input error (exit code 2) naming the stage
/// and the study's run stages when the stage does not exist or is not a run stage, for
/// `command` (e.g. "whirl export"), which reads run stages' checkpoints.
pub fn run_stage_nodes(study: &Study, stage: &str, command: &str) -> Result<Vec<usize>, Error> {
    let nodes = study.stage_nodes(stage)?;
    let is_run = |i: usize| matches!(study.nodes[i].task, Task::Run(_));
    if !is_run(nodes[0]) {
        let runs: Vec<&str> = study
            .stage_ids()
            .into_iter()
            .filter(|s| study.nodes_of(s).first().is_some_and(|&i| is_run(i)))
            .collect();
        return Err(Error::Input(format!(
            "{}: stage `{stage}` is a {} stage; `{command}` reads the checkpoints of run stages, and this study's are: {}",
            study.path.display(),
            study.nodes[nodes[0]].kind().name(),
            if runs.is_empty() { "(none)".to_string() } else { runs.join(", ") }
        )));
    }
    Ok(nodes)
}

/// The folder name of a branch: its sweep values from the node id (`after[bend_per_nm=0.002]`
/// -> `bend_per_nm-0.002`), with `=` as `-`, `,` as `_`, and anything but ASCII letters, digits,
/// `.`, `-` and `_` as `_`.
pub fn branch_folder(node_id: &str, stage: &str) -> String {
    let label = node_id
        .strip_prefix(stage)
        .unwrap_or(node_id)
        .trim_start_matches('[')
        .trim_end_matches(']');
    let name: String = label
        .chars()
        .map(|c| match c {
            '=' => '-',
            c if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_') => c,
            _ => '_',
        })
        .collect();
    if name.is_empty() || name.chars().all(|c| c == '.') {
        "branch".to_string()
    } else {
        name
    }
}

/// One folder name per node (`None`: the export folder itself, for an unswept stage); names that
/// would coincide get `-2`, `-3`, ... appended.
fn branch_folders(view: &StudyView, nodes: &[usize]) -> Vec<Option<String>> {
    if nodes.len() == 1 {
        return vec![None];
    }
    let mut used = std::collections::HashSet::new();
    nodes
        .iter()
        .map(|&i| {
            let node = &view.study.nodes[i];
            let base = branch_folder(&node.id, &node.stage);
            let mut name = base.clone();
            let mut n = 1;
            while !used.insert(name.clone()) {
                n += 1;
                name = format!("{base}-{n}");
            }
            Some(name)
        })
        .collect()
}

/// Refuses an export folder inside the store: export only reads the store.
fn check_outside_store(store: &Path, out: &Path) -> Result<(), Error> {
    let Ok(store) = store.canonicalize() else {
        return Ok(());
    };
    // The nearest existing ancestor of `out`, resolved, with the rest appended.
    let mut existing = out.to_path_buf();
    let mut rest = Vec::new();
    let resolved = loop {
        if let Ok(p) = existing.canonicalize() {
            break rest.iter().rev().fold(p, |p: PathBuf, c| p.join(c));
        }
        match (existing.file_name(), existing.parent()) {
            (Some(name), Some(parent)) => {
                rest.push(name.to_os_string());
                existing = if parent.as_os_str().is_empty() {
                    PathBuf::from(".")
                } else {
                    parent.to_path_buf()
                };
            }
            _ => return Ok(()),
        }
    };
    if resolved.starts_with(&store) {
        return Err(Error::Input(format!(
            "--vtk {}: the export folder is inside the store {}; choose a folder outside it",
            out.display(),
            store.display()
        )));
    }
    Ok(())
}

/// The link topology and per-point labels of a lattice, computed once per branch.
struct Topology {
    connectivity: Vec<i64>,
    offsets: Vec<i64>,
    rest_length: Vec<f64>,
    inter_layer: Vec<u8>,
    link_offset: Vec<i32>,
    layer: Vec<u8>,
    subunit: Vec<i32>,
    motor: Vec<u8>,
}

impl Topology {
    fn of(model: &Model) -> Topology {
        let lat = &model.lattice;
        let (links, _) = model.springs();
        let n = lat.point_count();
        Topology {
            connectivity: links
                .iter()
                .flat_map(|l| [l.k1 as i64, l.k2 as i64])
                .collect(),
            offsets: (1..=links.len() as i64).map(|c| 2 * c).collect(),
            rest_length: links.iter().map(|l| l.rest_length).collect(),
            inter_layer: links
                .iter()
                .map(|l| matches!(l.kind, LinkKind::InterLayer { .. }) as u8)
                .collect(),
            link_offset: links
                .iter()
                .map(|l| match l.kind {
                    LinkKind::InLayer { offset, .. } => offset as i32,
                    LinkKind::InterLayer { offset } => offset as i32,
                })
                .collect(),
            layer: (0..n)
                .map(|k| (lat.layer_of(k).0 == Layer::Inner) as u8)
                .collect(),
            subunit: (0..n).map(|k| lat.layer_of(k).1 as i32).collect(),
            motor: (0..n).map(|k| lat.is_motor(k) as u8).collect(),
        }
    }
}

/// Exports the checkpoints of node `i` (a done run node ending at step `target`) into `dir`.
fn export_node(view: &StudyView, i: usize, target: u64, dir: &Path) -> Result<BranchExport, Error> {
    let node = &view.study.nodes[i];
    // One thread: the thread count is not physics, and export solves no fluid.
    let model = Model::with_threads(&node.scene, 1)?;
    let topology = Topology::of(&model);
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        context: format!("creating the export folder {}", dir.display()),
        source,
    })?;
    let steps: Vec<u64> = view
        .checkpoint_steps(i)?
        .into_iter()
        .filter(|&s| s <= target)
        .collect();
    let n = model.lattice.point_count();
    let (mut elastic, mut total) = (vec![[0.0; 3]; n], vec![[0.0; 3]; n]);
    let (mut filament, mut markers) = (Vec::new(), Vec::new());
    for &step in &steps {
        let cp = view
            .checkpoint(i, step)?
            .expect("export_vtk checks that the node is done");
        let what = format!("{} checkpoint at step {step}", node.id);
        let state = crate::workflow::stages::checkpoint_to_state(&model, &cp, &what)?;
        let energy = model.elastic_force(&state.positions, &mut elastic)?;
        model.total_force(&state.positions, &mut total)?;
        let header = format!("whirl {}: {what}", env!("CARGO_PKG_VERSION"));
        let file = format!("filament_{step:012}.vtp");
        let bytes = filament_vtp(&header, &topology, &state, &elastic, &total, energy);
        write_atomic(dir, &file, &bytes)?;
        filament.push((state.time, file));
        if let Some(m) = &state.markers {
            let file = format!("markers_{step:012}.vtp");
            write_atomic(dir, &file, &markers_vtp(&header, &state, m))?;
            markers.push((state.time, file));
        }
    }
    let filament_pvd = dir.join("filament.pvd");
    write_atomic(dir, "filament.pvd", pvd(&filament).as_bytes())?;
    let markers_pvd = if model.scene.markers.is_some() {
        write_atomic(dir, "markers.pvd", pvd(&markers).as_bytes())?;
        Some(dir.join("markers.pvd"))
    } else {
        None
    };
    Ok(BranchExport {
        node: node.id.clone(),
        dir: dir.to_path_buf(),
        filament_pvd,
        markers_pvd,
        steps,
    })
}

/// Writes `bytes` to `dir/name` atomically: a temporary file in `dir`, fsynced and renamed.
fn write_atomic(dir: &Path, name: &str, bytes: &[u8]) -> Result<(), Error> {
    Ok(crate::store::fsio::write_file_atomic(
        dir,
        &dir.join(name),
        bytes,
    )?)
}

/// The `units` field array of every file.
const UNITS: &[&str] = &[
    "position_nm: nm",
    "elastic_force_dyne: dyne",
    "force_dyne: dyne",
    "TimeValue: s",
    "elastic_energy_erg: erg",
    "motor_angle_rad: rad",
];

/// The filament file of `state`.
fn filament_vtp(
    header: &str,
    t: &Topology,
    state: &State,
    elastic: &[[f64; 3]],
    total: &[[f64; 3]],
    energy: f64,
) -> Vec<u8> {
    let strain: Vec<f64> = t
        .connectivity
        .chunks(2)
        .zip(&t.rest_length)
        .map(|(k, &l0)| {
            crate::physics::lattice::distance(
                state.positions[k[0] as usize],
                state.positions[k[1] as usize],
            ) / l0
                - 1.0
        })
        .collect();
    let mut v = Vtp::new(header);
    v.field_data(
        state,
        &[
            ("elastic_energy_erg", energy),
            ("motor_angle_rad", state.motor_angle),
        ],
    );
    let _ = writeln!(
        v.xml,
        "    <Piece NumberOfPoints=\"{}\" NumberOfVerts=\"0\" NumberOfLines=\"{}\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">",
        state.positions.len(),
        strain.len()
    );
    v.xml
        .push_str("      <PointData Scalars=\"layer\" Vectors=\"elastic_force_dyne\">\n");
    v.array("layer", 1, Values::U8(&t.layer));
    v.array("subunit", 1, Values::I32(&t.subunit));
    v.array("motor", 1, Values::U8(&t.motor));
    v.array("elastic_force_dyne", 3, Values::F64(elastic.as_flattened()));
    v.array("force_dyne", 3, Values::F64(total.as_flattened()));
    v.xml.push_str("      </PointData>\n");
    v.xml.push_str("      <CellData Scalars=\"strain\">\n");
    v.array("strain", 1, Values::F64(&strain));
    v.array("inter_layer", 1, Values::U8(&t.inter_layer));
    v.array("offset", 1, Values::I32(&t.link_offset));
    v.xml.push_str("      </CellData>\n");
    v.points(&state.positions);
    v.xml.push_str("      <Lines>\n");
    v.array("connectivity", 1, Values::I64(&t.connectivity));
    v.array("offsets", 1, Values::I64(&t.offsets));
    v.xml.push_str("      </Lines>\n");
    v.finish()
}

/// The markers file of `state`.
fn markers_vtp(header: &str, state: &State, markers: &[[f64; 3]]) -> Vec<u8> {
    let mut v = Vtp::new(header);
    v.field_data(state, &[]);
    let _ = writeln!(
        v.xml,
        "    <Piece NumberOfPoints=\"{0}\" NumberOfVerts=\"{0}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">",
        markers.len()
    );
    v.points(markers);
    let ids: Vec<i64> = (0..markers.len() as i64).collect();
    let offsets: Vec<i64> = (1..=markers.len() as i64).collect();
    v.xml.push_str("      <Verts>\n");
    v.array("connectivity", 1, Values::I64(&ids));
    v.array("offsets", 1, Values::I64(&offsets));
    v.xml.push_str("      </Verts>\n");
    v.finish()
}

/// A collection of `(time (s), file)` for ParaView.
fn pvd(files: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (time, file) in files {
        let _ = writeln!(
            s,
            "    <DataSet timestep=\"{time:e}\" group=\"\" part=\"0\" file=\"{file}\"/>"
        );
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

/// The data of one array.
enum Values<'a> {
    F64(&'a [f64]),
    I64(&'a [i64]),
    I32(&'a [i32]),
    U8(&'a [u8]),
}

/// A PolyData file being assembled: the XML, and the raw bytes appended after it (each array a
/// UInt64 byte count and its little-endian values).
struct Vtp {
    xml: String,
    appended: Vec<u8>,
}

impl Vtp {
    fn new(header: &str) -> Vtp {
        let mut xml = String::from("<?xml version=\"1.0\"?>\n");
        // A comment may not contain "--".
        let _ = writeln!(
            xml,
            "<!-- {}; positions in nm, forces in dyne, TimeValue in s -->",
            header.replace("--", "- -")
        );
        xml.push_str("<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <PolyData>\n");
        Vtp {
            xml,
            appended: Vec::new(),
        }
    }

    /// The FieldData: the time, the step, the scalars `extra` and the units.
    fn field_data(&mut self, state: &State, extra: &[(&str, f64)]) {
        self.xml.push_str("    <FieldData>\n");
        self.array("TimeValue", 1, Values::F64(&[state.time]));
        self.array("step", 1, Values::I64(&[state.step as i64]));
        for (name, value) in extra {
            self.array(name, 1, Values::F64(&[*value]));
        }
        let _ = writeln!(
            self.xml,
            "        <DataArray type=\"String\" Name=\"units\" NumberOfTuples=\"{}\" format=\"ascii\">",
            UNITS.len()
        );
        for u in UNITS {
            let codes: Vec<String> = u.bytes().chain([0]).map(|b| b.to_string()).collect();
            let _ = writeln!(self.xml, "          {}", codes.join(" "));
        }
        self.xml
            .push_str("        </DataArray>\n    </FieldData>\n");
    }

    fn points(&mut self, positions: &[[f64; 3]]) {
        let nm: Vec<f64> = positions.as_flattened().iter().map(|&x| to_nm(x)).collect();
        self.xml.push_str("      <Points>\n");
        self.array("position_nm", 3, Values::F64(&nm));
        self.xml.push_str("      </Points>\n");
    }

    /// Describes an array in the XML and appends its bytes.
    fn array(&mut self, name: &str, components: usize, values: Values) {
        let offset = self.appended.len();
        let (ty, bytes, size): (&str, Vec<u8>, usize) = match values {
            Values::F64(v) => (
                "Float64",
                v.iter().flat_map(|x| x.to_le_bytes()).collect(),
                8,
            ),
            Values::I64(v) => ("Int64", v.iter().flat_map(|x| x.to_le_bytes()).collect(), 8),
            Values::I32(v) => ("Int32", v.iter().flat_map(|x| x.to_le_bytes()).collect(), 4),
            Values::U8(v) => ("UInt8", v.to_vec(), 1),
        };
        // Field arrays need their tuple count; the others may have it.
        let tuples = bytes.len() / size / components;
        self.appended
            .extend_from_slice(&(bytes.len() as u64).to_le_bytes());
        self.appended.extend_from_slice(&bytes);
        let _ = writeln!(
            self.xml,
            "        <DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{components}\" NumberOfTuples=\"{tuples}\" format=\"appended\" offset=\"{offset}\"/>"
        );
    }

    /// Closes the piece and the document and appends the raw data.
    fn finish(mut self) -> Vec<u8> {
        self.xml
            .push_str("    </Piece>\n  </PolyData>\n  <AppendedData encoding=\"raw\">\n   _");
        let mut out = self.xml.into_bytes();
        out.extend_from_slice(&self.appended);
        out.extend_from_slice(b"\n  </AppendedData>\n</VTKFile>\n");
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn branch_folders_are_the_sweep_values() {
        assert_eq!(
            branch_folder("after[bend_per_nm=0.002]", "after"),
            "bend_per_nm-0.002"
        );
        assert_eq!(
            branch_folder("run[scene.motor_force_dyne=2e-12,bend_per_nm=1]", "run"),
            "scene.motor_force_dyne-2e-12_bend_per_nm-1"
        );
        assert_eq!(branch_folder("run[a=../x]", "run"), "a-.._x");
        assert_eq!(branch_folder("run", "run"), "branch");
    }

    #[test]
    fn appended_offsets_point_at_each_block() {
        let mut v = Vtp::new("t");
        v.array("a", 1, Values::F64(&[1.5, 2.5]));
        v.array("b", 1, Values::U8(&[7]));
        assert!(v.xml.contains("Name=\"a\" NumberOfComponents=\"1\" NumberOfTuples=\"2\" format=\"appended\" offset=\"0\""));
        assert!(v.xml.contains("Name=\"b\" NumberOfComponents=\"1\" NumberOfTuples=\"1\" format=\"appended\" offset=\"24\""));
        assert_eq!(&v.appended[..8], &16u64.to_le_bytes());
        assert_eq!(&v.appended[8..16], &1.5f64.to_le_bytes());
        assert_eq!(&v.appended[24..32], &1u64.to_le_bytes());
        assert_eq!(v.appended[32], 7);
    }
}
