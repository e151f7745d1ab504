//! Studies: a study file ([`file`]) is read, validated and expanded into a DAG of nodes, one per
//! stage and sweep branch, in an order where every node comes after its input. Validation runs
//! before anything is computed; every error names the file, line and column and says what would
//! be valid.

pub mod file;
pub mod run_end;
mod task;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::physics::elastic::moduli::ModuliParams;
use crate::physics::scene::Scene;
pub use file::{BisectDecide, BisectParameter, ReportKind, StageKind};
use file::{FromSpec, StageSpec, StudyFile, FORMAT_VERSION};
pub use run_end::{Decides, Ending, RunEnd, UntilDecided};

/// A study file that cannot be used, with where and why.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{path}{}: {message}", location(*.line, *.column))]
pub struct StudyError {
    /// The study file.
    pub path: String,
    /// 1-based line; 0 for the file as a whole (it cannot be read).
    pub line: usize,
    /// 1-based column; 0 with line 0.
    pub column: usize,
    /// What is wrong and what would be valid.
    pub message: String,
}

/// Where in its input's trajectory a node starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum At {
    /// The input's result: a run's last step, or a perturb's or lattice's state.
    Result,
    /// A given step of a run.
    Step(u64),
}

/// Where a node starts: the node it reads (an index into [`Study::nodes`], always smaller than
/// the reader's own) and where in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Input {
    /// The node read.
    pub node: usize,
    /// Where in it.
    pub at: At,
}

/// What a node computes, and from which input: every kind but a lattice has one.
#[derive(Debug, Clone, PartialEq)]
pub enum Task {
    /// Build the lattice.
    Lattice,
    /// Measure the moduli of the input lattice.
    Moduli {
        /// The lattice stage.
        from: Input,
        /// The measurement's parameters.
        params: ModuliParams,
    },
    /// Integrate to where its end says.
    Run(RunTask),
    /// Bend the free part of the input state.
    Perturb {
        /// The state bent: a lattice's, a perturb's or a run's.
        from: Input,
        /// Curvature (1/nm).
        bend_per_nm: f64,
    },
    /// Analyse the input run over a window.
    Analyze {
        /// The run stage.
        from: Input,
        /// The window [start, end] (s).
        window_s: [f64; 2],
        /// The task of that run: the analysis reads it to its end.
        run: RunTask,
    },
    /// Bisect the twirling / overwhirling boundary (or the bend's growth rate's sign) in one
    /// parameter, each probe an ordinary run.
    Bisect {
        /// The lattice (or state) each probe starts from.
        from: Input,
        /// The bracket, the probes and what decides them.
        bisection: Bisection,
    },
}

/// A run's task: the state it starts from, where it ends and how often it saves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunTask {
    /// The start state: a lattice's, a perturb's or a run's.
    pub from: Input,
    /// Where the run ends.
    pub end: RunEnd,
    /// Steps between checkpoints.
    pub checkpoint_every: u64,
}

impl Task {
    /// The stage kind this task belongs to.
    pub fn kind(&self) -> StageKind {
        match self {
            Task::Lattice => StageKind::Lattice,
            Task::Moduli { .. } => StageKind::Moduli,
            Task::Run(_) => StageKind::Run,
            Task::Perturb { .. } => StageKind::Perturb,
            Task::Analyze { .. } => StageKind::Analyze,
            Task::Bisect { .. } => StageKind::Bisect,
        }
    }

    /// The input it reads: `None` only for a lattice.
    pub fn input(&self) -> Option<Input> {
        match *self {
            Task::Lattice => None,
            Task::Moduli { from, .. }
            | Task::Run(RunTask { from, .. })
            | Task::Perturb { from, .. }
            | Task::Analyze { from, .. }
            | Task::Bisect { from, .. } => Some(from),
        }
    }
}

/// A bisect stage's task: what it varies over which bracket, how its probes run and what
/// decides their side of the boundary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bisection {
    /// The parameter varied.
    pub parameter: BisectParameter,
    /// [low, high].
    pub bracket: [f64; 2],
    /// Midpoint probes after the two ends.
    pub iterations: u32,
    /// What decides a probe's side of the boundary.
    pub decide: BisectDecide,
    /// Where each probe run ends, as a run stage's.
    pub end: RunEnd,
    /// Steps between a probe's checkpoints.
    pub checkpoint_every: u64,
    /// The analysis window [start, end] (s).
    pub window_s: [f64; 2],
}

/// One node of the DAG: a stage, or one branch of a swept stage.
#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    /// The stage id, with the branch's sweep values, e.g. `bent[bend_per_nm=0.001]`.
    pub id: String,
    /// The stage id as written.
    pub stage: String,
    /// The resolved scene: the study's `[scene]`, the stage's overrides, the branch's values.
    pub scene: Scene,
    /// What it computes, from which input.
    pub task: Task,
}

impl Node {
    /// The stage's kind.
    pub fn kind(&self) -> StageKind {
        self.task.kind()
    }

    /// Its input: `None` only for a lattice.
    pub fn input(&self) -> Option<Input> {
        self.task.input()
    }
}

/// A validated study: its nodes in dependency order.
#[derive(Debug, Clone, PartialEq)]
pub struct Study {
    /// The study's name.
    pub name: String,
    /// The file it came from.
    pub path: PathBuf,
    /// The report section it feeds.
    pub report: Option<ReportKind>,
    /// The nodes; every node's input comes before it.
    pub nodes: Vec<Node>,
}

impl Study {
    /// The nodes of stage `id` (one per branch), by index.
    pub fn nodes_of(&self, stage: &str) -> Vec<usize> {
        (0..self.nodes.len())
            .filter(|&i| self.nodes[i].stage == stage)
            .collect()
    }

    /// The stage ids, in the order of the nodes.
    pub fn stage_ids(&self) -> Vec<&str> {
        let mut ids: Vec<&str> = self.nodes.iter().map(|n| n.stage.as_str()).collect();
        ids.dedup();
        ids
    }

    /// The nodes of stage `id` (one per branch), by index; an input error naming the study and
    /// its stages if it has no such stage.
    pub fn stage_nodes(&self, stage: &str) -> Result<Vec<usize>, crate::Error> {
        let nodes = self.nodes_of(stage);
        if nodes.is_empty() {
            return Err(crate::Error::Input(format!(
                "{}: no stage `{stage}`; the stages are: {}",
                self.path.display(),
                self.stage_ids().join(", ")
            )));
        }
        Ok(nodes)
    }

    /// The nodes `targets` and everything they need, in dependency order, each analysis right
    /// after the run it reads: an analysis costs little beside its run, so a study interrupted
    /// between runs keeps the analyses of the runs it finished (and the report shows them).
    pub fn closure(&self, targets: &[usize]) -> Vec<usize> {
        let mut need = vec![false; self.nodes.len()];
        for &t in targets {
            let mut i = Some(t);
            while let Some(k) = i {
                need[k] = true;
                i = self.nodes[k].input().map(|from| from.node);
            }
        }
        let analysis_of = |i: usize| match self.nodes[i].task {
            Task::Analyze { from, .. } => Some(from.node),
            _ => None,
        };
        let mut order = Vec::new();
        for i in (0..self.nodes.len()).filter(|&i| need[i] && analysis_of(i).is_none()) {
            order.push(i);
            order.extend(
                (i + 1..self.nodes.len()).filter(|&j| need[j] && analysis_of(j) == Some(i)),
            );
        }
        order
    }
}

/// Byte offset to 1-based line and column.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before
        .rfind('\n')
        .map_or(before.len(), |p| before.len() - p - 1)
        + 1;
    (line, column)
}

/// The reader's context: the file's path and text, for locating errors.
struct Source<'a> {
    path: &'a Path,
    text: &'a str,
}

impl Source<'_> {
    fn error(&self, offset: usize, message: impl Into<String>) -> StudyError {
        let (line, column) = line_column(self.text, offset);
        StudyError {
            path: self.path.display().to_string(),
            line,
            column,
            message: message.into(),
        }
    }

    /// The offset of `key = ` within the stage block that starts at `from` (up to the next
    /// `[[stage]]`), or of the block itself if the key is not written there.
    fn key_in_block(&self, from: usize, key: &str) -> usize {
        let start = self.text[..from.min(self.text.len())]
            .rfind("[[stage]]")
            .unwrap_or(0);
        let end = self.text[from.min(self.text.len())..]
            .find("[[stage]]")
            .map_or(self.text.len(), |e| from + e);
        let block = &self.text[start..end];
        let mut search = 0;
        while let Some(p) = block[search..].find(key) {
            let at = search + p;
            let before_ok = at == 0
                || !block.as_bytes()[at - 1].is_ascii_alphanumeric()
                    && block.as_bytes()[at - 1] != b'_';
            let rest = block[at + key.len()..].trim_start();
            if before_ok && (rest.starts_with('=') || rest.starts_with('.')) {
                return start + at;
            }
            search = at + key.len();
        }
        // Not in the stage block: in the study's [scene], or the block's start.
        self.text
            .find(&format!("{key} ="))
            .or_else(|| self.text.find(&format!("{key}=")))
            .unwrap_or(start)
    }
}

/// Deep-merges `over` into `base`: tables merge key by key, other values replace.
fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Sets the value at a dotted path (`lattice.inner_radius_nm`) in a table.
fn set_path(table: &mut toml::Table, path: &str, value: toml::Value) {
    match path.split_once('.') {
        Some((head, rest)) => {
            let entry = table
                .entry(head.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            if let toml::Value::Table(t) = entry {
                set_path(t, rest, value);
            }
        }
        None => {
            table.insert(path.to_string(), value);
        }
    }
}

/// The stage fields that a sweep may vary, besides `scene.*`.
const SWEEPABLE: [&str; 3] = ["bend_per_nm", "duration_s", "checkpoint_every_s"];

/// The JSON Schema of study files, generated from [`file::StudyFile`], as written to
/// `schemas/study.schema.json` (a test keeps the two in sync).
pub fn schema_text() -> String {
    let schema = schemars::schema_for!(file::StudyFile);
    serde_json::to_string_pretty(&schema).expect("a schema is JSON") + "\n"
}

/// `:line:column` of a [`StudyError`], nothing for the file as a whole (line 0).
fn location(line: usize, column: usize) -> String {
    if line == 0 {
        String::new()
    } else {
        format!(":{line}:{column}")
    }
}

/// Reads, validates and expands the study file at `path`.
pub fn load(path: &Path) -> Result<Study, StudyError> {
    let whole = |message: String| StudyError {
        path: path.display().to_string(),
        line: 0,
        column: 0,
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| {
        whole(match e.kind() {
            std::io::ErrorKind::NotFound => {
                "no such study file; check the path (the studies are in studies/*.toml)".into()
            }
            _ => format!("cannot read the study file: {e}"),
        })
    })?;
    let text = String::from_utf8(bytes).map_err(|e| {
        whole(format!(
            "the study file is not UTF-8 text (an invalid byte at offset {}); save it as UTF-8",
            e.utf8_error().valid_up_to()
        ))
    })?;
    parse(path, &text)
}

/// Validates and expands a study file's `text` (read from `path`, for messages).
pub fn parse(path: &Path, text: &str) -> Result<Study, StudyError> {
    let src = Source { path, text };
    let typed: StudyFile = toml::from_str(text).map_err(|e| {
        let offset = e.span().map_or(0, |s| s.start);
        src.error(offset, e.message().trim().to_string())
    })?;
    let raw: toml::Table =
        toml::from_str(text).expect("a file that parsed typed parses as a table");
    if *typed.version.get_ref() != FORMAT_VERSION {
        return Err(src.error(
            typed.version.span().start,
            format!("study format version {} is not supported; this whirl reads version {FORMAT_VERSION}", typed.version.get_ref()),
        ));
    }
    let empty = toml::Table::new();
    let scene_defaults = raw
        .get("scene")
        .and_then(|v| v.as_table())
        .unwrap_or(&empty);
    let raw_stages: Vec<&toml::Table> = raw
        .get("stage")
        .and_then(|v| v.as_array())
        .map_or(Vec::new(), |a| {
            a.iter().filter_map(|s| s.as_table()).collect()
        });
    if typed.stages.is_empty() {
        return Err(src.error(
            0,
            "the study has no stages; add at least one [[stage]] with an id and a kind",
        ));
    }
    // Ids: well-formed and unique.
    let mut by_id: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, s) in typed.stages.iter().enumerate() {
        let id = s.id.get_ref().as_str();
        if id.is_empty()
            || !id
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err(src.error(
                s.id.span().start,
                format!("stage id `{id}` is not valid: use letters, digits, `_` and `-`"),
            ));
        }
        if by_id.insert(id, i).is_some() {
            return Err(src.error(
                s.id.span().start,
                format!("stage id `{id}` is used twice; every stage needs its own id"),
            ));
        }
    }
    // Inputs: present where needed, existing, of a fitting kind.
    let mut input_of: Vec<Option<usize>> = vec![None; typed.stages.len()];
    for (i, s) in typed.stages.iter().enumerate() {
        check_fields(&src, s)?;
        match (&s.from, s.kind) {
            (None, StageKind::Lattice) => {}
            (Some(f), StageKind::Lattice) => {
                return Err(src.error(
                    f.span().start,
                    format!(
                        "stage `{}`: a lattice stage starts from nothing; remove `from`",
                        s.id.get_ref()
                    ),
                ))
            }
            (None, kind) => {
                let kinds: Vec<&str> = kind.inputs().iter().map(|k| k.name()).collect();
                return Err(src.error(
                    s.id.span().start,
                    format!(
                        "stage `{}` ({}) needs `from`: the id of a {} stage",
                        s.id.get_ref(),
                        kind.name(),
                        kinds.join(" or ")
                    ),
                ));
            }
            (Some(f), kind) => {
                let name = f.get_ref().stage();
                let Some(&j) = by_id.get(name) else {
                    let known: Vec<&str> = by_id.keys().copied().collect();
                    return Err(src.error(
                        f.span().start,
                        format!("stage `{}`: `from` names the unknown stage `{name}`; the stages are: {}", s.id.get_ref(), known.join(", ")),
                    ));
                };
                let parent = typed.stages[j].kind;
                if !kind.inputs().contains(&parent) {
                    let kinds: Vec<&str> = kind.inputs().iter().map(|k| k.name()).collect();
                    return Err(src.error(
                        f.span().start,
                        format!(
                            "stage `{}` ({}) cannot start from `{name}` ({}); it starts from a {} stage",
                            s.id.get_ref(),
                            kind.name(),
                            parent.name(),
                            kinds.join(" or ")
                        ),
                    ));
                }
                if matches!(f.get_ref(), FromSpec::At(_)) && parent != StageKind::Run {
                    return Err(src.error(f.span().start, format!("stage `{}`: a saved step can only be taken from a run stage, and `{name}` is a {}", s.id.get_ref(), parent.name())));
                }
                input_of[i] = Some(j);
            }
        }
    }
    let order = topological_order(&src, &typed.stages, &input_of)?;
    // Expand into nodes, in dependency order.
    let mut nodes: Vec<Node> = Vec::new();
    let mut nodes_of_stage: Vec<Vec<usize>> = vec![Vec::new(); typed.stages.len()];
    for &i in &order {
        let spec = &typed.stages[i];
        let raw_stage = raw_stages[i];
        let stage_scene = raw_stage
            .get("scene")
            .and_then(|v| v.as_table())
            .unwrap_or(&empty);
        let branches = sweep_branches(&src, spec)?;
        let parents: Vec<Option<usize>> = match input_of[i] {
            None => vec![None],
            Some(j) => nodes_of_stage[j].iter().map(|&n| Some(n)).collect(),
        };
        for parent in parents {
            for branch in &branches {
                let mut scene_table = scene_defaults.clone();
                merge(&mut scene_table, stage_scene);
                let mut spec = spec.clone();
                for (name, value) in branch {
                    match name.strip_prefix("scene.") {
                        Some(path) => set_path(&mut scene_table, path, value.clone()),
                        None => {
                            let v = value
                                .as_float()
                                .or_else(|| value.as_integer().map(|i| i as f64))
                                .ok_or_else(|| {
                                    src.error(
                                        spec.id.span().start,
                                        format!(
                                            "stage `{}`: sweep values of `{name}` must be numbers",
                                            spec.id.get_ref()
                                        ),
                                    )
                                })?;
                            match name.as_str() {
                                "bend_per_nm" => spec.bend_per_nm = Some(v),
                                "duration_s" => spec.duration_s = Some(v),
                                _ => spec.checkpoint_every_s = Some(v),
                            }
                        }
                    }
                }
                let scene: Scene =
                    toml::Value::Table(scene_table)
                        .try_into()
                        .map_err(|e: toml::de::Error| {
                            src.error(
                                spec.id.span().start,
                                format!(
                                    "stage `{}`: scene: {}",
                                    spec.id.get_ref(),
                                    e.message().trim()
                                ),
                            )
                        })?;
                scene.validate().map_err(|e| {
                    let key = e.name.rsplit('.').next().unwrap_or(&e.name).to_string();
                    src.error(
                        src.key_in_block(spec.id.span().start, &key),
                        format!("stage `{}`: {e}", spec.id.get_ref()),
                    )
                })?;
                let parent_node = parent.map(|p| &nodes[p]);
                let label = branch_label(parent_node, branch);
                let input = match (parent, &spec.from) {
                    (Some(p), Some(f)) => Some(Input {
                        node: p,
                        at: at_step(&src, &spec, f, &nodes[p])?,
                    }),
                    _ => None,
                };
                if let Some(from) = input {
                    check_compatible(&src, &spec, &scene, &nodes[from.node])?;
                }
                let task = task::task(&src, &spec, &scene, input.map(|i| (i, &nodes[i.node])))?;
                check_window_in_run(&src, &spec, &task, &scene, &nodes)?;
                nodes_of_stage[i].push(nodes.len());
                nodes.push(Node {
                    id: format!("{}{label}", spec.id.get_ref()),
                    stage: spec.id.get_ref().clone(),
                    scene,
                    task,
                });
            }
        }
    }
    Ok(Study {
        name: typed.name,
        path: path.to_path_buf(),
        report: typed.report,
        nodes,
    })
}

/// Each stage kind's own fields: present where needed, absent elsewhere.
fn check_fields(src: &Source, s: &StageSpec) -> Result<(), StudyError> {
    let id = s.id.get_ref();
    const RUNS: &[StageKind] = &[StageKind::Run, StageKind::Bisect];
    const BISECT: &[StageKind] = &[StageKind::Bisect];
    let fields: [(&str, bool, &[StageKind]); 12] = [
        ("duration_s", s.duration_s.is_some(), RUNS),
        ("checkpoint_every_s", s.checkpoint_every_s.is_some(), RUNS),
        ("end_at_overwhirling", s.end_at_overwhirling.is_some(), RUNS),
        ("until_decided", s.until_decided.is_some(), RUNS),
        ("longest_duration_s", s.longest_duration_s.is_some(), RUNS),
        (
            "bend_per_nm",
            s.bend_per_nm.is_some(),
            &[StageKind::Perturb],
        ),
        (
            "window_s",
            s.window_s.is_some(),
            &[StageKind::Analyze, StageKind::Bisect],
        ),
        ("moduli", s.moduli.is_some(), &[StageKind::Moduli]),
        ("parameter", s.parameter.is_some(), BISECT),
        ("bracket", s.bracket.is_some(), BISECT),
        ("iterations", s.iterations.is_some(), BISECT),
        ("decide", s.decide.is_some(), BISECT),
    ];
    for (name, present, kinds) in fields {
        if present && !kinds.contains(&s.kind) {
            return Err(src.error(
                src.key_in_block(s.id.span().start, name),
                format!(
                    "stage `{id}` ({}): `{name}` belongs to {} stages only; remove it",
                    s.kind.name(),
                    kinds
                        .iter()
                        .map(|k| k.name())
                        .collect::<Vec<_>>()
                        .join(" and ")
                ),
            ));
        }
    }
    if let Some(sw) = &s.sweep {
        for (name, values) in sw.get_ref() {
            let ok = name.starts_with("scene.")
                || (SWEEPABLE.contains(&name.as_str()) && kind_has(s.kind, name));
            if !ok {
                return Err(src.error(
                    sw.span().start,
                    format!(
                        "stage `{id}`: cannot sweep `{name}`; a {} stage sweeps `scene.<field>`{}",
                        s.kind.name(),
                        SWEEPABLE
                            .iter()
                            .filter(|f| kind_has(s.kind, f))
                            .map(|f| format!(" or `{f}`"))
                            .collect::<String>()
                    ),
                ));
            }
            if values.is_empty() {
                return Err(src.error(
                    sw.span().start,
                    format!("stage `{id}`: the sweep of `{name}` has no values"),
                ));
            }
        }
    }
    let swept = |name: &str| {
        s.sweep
            .as_ref()
            .is_some_and(|sw| sw.get_ref().contains_key(name))
    };
    let required: &[&str] = match s.kind {
        StageKind::Run => &["duration_s"],
        StageKind::Perturb => &["bend_per_nm"],
        StageKind::Analyze => &["window_s"],
        StageKind::Bisect => &[
            "parameter",
            "bracket",
            "iterations",
            "duration_s",
            "window_s",
        ],
        _ => &[],
    };
    for name in required {
        let present = match *name {
            "duration_s" => s.duration_s.is_some(),
            "bend_per_nm" => s.bend_per_nm.is_some(),
            "parameter" => s.parameter.is_some(),
            "bracket" => s.bracket.is_some(),
            "iterations" => s.iterations.is_some(),
            _ => s.window_s.is_some(),
        };
        if !present && !swept(name) {
            return Err(src.error(
                s.id.span().start,
                format!("stage `{id}` ({}) needs `{name}`", s.kind.name()),
            ));
        }
    }
    Ok(())
}

fn kind_has(kind: StageKind, field: &str) -> bool {
    match field {
        "bend_per_nm" => kind == StageKind::Perturb,
        _ => matches!(kind, StageKind::Run | StageKind::Bisect),
    }
}

/// The stages in an order where every stage comes after its input; a cycle is an error that
/// shows the cycle.
fn topological_order(
    src: &Source,
    stages: &[StageSpec],
    input_of: &[Option<usize>],
) -> Result<Vec<usize>, StudyError> {
    let mut order = Vec::with_capacity(stages.len());
    let mut state = vec![0u8; stages.len()]; // 0 new, 1 on the path, 2 done
    for start in 0..stages.len() {
        let mut path = Vec::new();
        let mut i = start;
        loop {
            match state[i] {
                2 => break,
                1 => {
                    let from = path.iter().position(|&p| p == i).unwrap_or(0);
                    let mut cycle: Vec<&str> = path[from..]
                        .iter()
                        .map(|p: &usize| stages[*p].id.get_ref().as_str())
                        .collect();
                    cycle.push(stages[i].id.get_ref().as_str());
                    return Err(src.error(
                        stages[i].id.span().start,
                        format!("the stages form a cycle: {} (each starts from the next); break it by starting one of them from a lattice", cycle.join(" <- ")),
                    ));
                }
                _ => {
                    state[i] = 1;
                    path.push(i);
                    match input_of[i] {
                        Some(j) => i = j,
                        None => break,
                    }
                }
            }
        }
        for &p in path.iter().rev() {
            state[p] = 2;
            order.push(p);
        }
    }
    Ok(order)
}

/// The branches of a stage's sweep: the cartesian product of its value lists, each as
/// (name, value) pairs in name order; one empty branch without a sweep.
fn sweep_branches(
    src: &Source,
    spec: &StageSpec,
) -> Result<Vec<Vec<(String, toml::Value)>>, StudyError> {
    let mut branches: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
    if let Some(sw) = &spec.sweep {
        for (name, values) in sw.get_ref() {
            if values.len() > 1000 {
                return Err(src.error(
                    sw.span().start,
                    format!(
                        "stage `{}`: the sweep of `{name}` has {} values; at most 1000",
                        spec.id.get_ref(),
                        values.len()
                    ),
                ));
            }
            branches = branches
                .into_iter()
                .flat_map(|b| {
                    values.iter().map(move |v| {
                        let mut b = b.clone();
                        b.push((name.clone(), v.clone()));
                        b
                    })
                })
                .collect();
        }
    }
    Ok(branches)
}

/// The branch label of a node: its input's label plus its own sweep values, e.g.
/// `[bend_per_nm=0.001]`.
fn branch_label(parent: Option<&Node>, branch: &[(String, toml::Value)]) -> String {
    let inherited = parent.and_then(|p| {
        p.id.find('[')
            .map(|i| p.id[i + 1..p.id.len() - 1].to_string())
    });
    let own = branch.iter().map(|(k, v)| {
        let value = v
            .as_float()
            .map_or_else(|| v.to_string(), |f| format!("{f:?}"));
        format!("{}={value}", k.strip_prefix("scene.").unwrap_or(k))
    });
    let parts: Vec<String> = inherited.into_iter().chain(own).collect();
    if parts.is_empty() {
        String::new()
    } else {
        format!("[{}]", parts.join(","))
    }
}

/// Where in its input a node starts.
fn at_step(
    src: &Source,
    spec: &StageSpec,
    from: &toml::Spanned<FromSpec>,
    input: &Node,
) -> Result<At, StudyError> {
    let FromSpec::At(at) = from.get_ref() else {
        return Ok(At::Result);
    };
    let id = spec.id.get_ref();
    let step = match (at.time_s, at.step) {
        (None, Some(s)) => s,
        (Some(t), None) if t.is_finite() && t >= 0.0 => (t / input.scene.dt_s).round() as u64,
        (Some(t), None) => {
            return Err(src.error(
                from.span().start,
                format!("stage `{id}`: `time_s` = {t} must be a finite number >= 0"),
            ))
        }
        (Some(_), Some(_)) | (None, None) => {
            return Err(src.error(
                from.span().start,
                format!("stage `{id}`: `from` needs exactly one of `time_s` or `step`"),
            ))
        }
    };
    if let Task::Run(RunTask { end, .. }) = input.task {
        // The furthest the run can go: a run that lasts until decided may end before it, which
        // reading the step finds out (exit 2, saying where the run ended).
        let steps = end.last_step();
        if step > steps {
            return Err(src.error(
                from.span().start,
                format!(
                    "stage `{}` starts from step {step} of `{}`, which runs only to step {steps} ({} s); lengthen `{}` or start earlier",
                    spec.id.get_ref(),
                    input.stage,
                    steps as f64 * input.scene.dt_s,
                    input.stage
                ),
            ));
        }
    }
    Ok(At::Step(step))
}

/// A state can only continue under a scene of the same shape: grid, box, lattice, placement,
/// inertia and markers. A stage that starts from a lattice stage must use the same lattice
/// geometry (its stiffness may differ: the lattice stage stores geometry only).
fn check_compatible(
    src: &Source,
    spec: &StageSpec,
    scene: &Scene,
    input: &Node,
) -> Result<(), StudyError> {
    if !matches!(
        spec.kind,
        StageKind::Run | StageKind::Perturb | StageKind::Bisect
    ) {
        return Ok(());
    }
    let a = &input.scene;
    let differs: Vec<(&str, bool)> = if input.kind() == StageKind::Lattice {
        vec![("lattice", a.lattice.geometry() != scene.lattice.geometry())]
    } else {
        vec![
            ("grid", a.grid != scene.grid),
            ("box_nm", a.box_nm != scene.box_nm),
            ("lattice", a.lattice != scene.lattice),
            ("offset_nm", a.offset_nm != scene.offset_nm),
            ("inertia", a.inertia != scene.inertia),
            ("markers", a.markers != scene.markers),
        ]
    };
    if let Some((name, _)) = differs.iter().find(|d| d.1) {
        return Err(src.error(
            src.key_in_block(spec.id.span().start, name),
            format!(
                "stage `{}` starts from the state of `{}` but changes the scene's `{name}`, which changes what the state is; only physics such as motor_force_dyne, spring, dt_s may change",
                spec.id.get_ref(),
                input.stage
            ),
        ));
    }
    Ok(())
}

/// Refuses an analysis window that ends a sample interval or more after the run it reads (an
/// analyze stage's input run, a bisection's own probe runs): no sample could lie there, and the
/// result would be recorded as if measured over the whole window. (Less is allowed: a window may
/// reach half a sample beyond the samples it holds, as precision studies set it.) `nodes` are
/// the nodes before this one.
fn check_window_in_run(
    src: &Source,
    spec: &StageSpec,
    task: &Task,
    scene: &Scene,
    nodes: &[Node],
) -> Result<(), StudyError> {
    let (window_s, steps, run_scene, run) = match task {
        Task::Analyze {
            from,
            window_s,
            run,
        } => {
            let node = &nodes[from.node];
            (
                *window_s,
                run.end.steps,
                &node.scene,
                format!("its run `{}`", node.stage),
            )
        }
        Task::Bisect { bisection: b, .. } => {
            (b.window_s, b.end.steps, scene, "its probe runs".to_string())
        }
        _ => return Ok(()),
    };
    let run_end_s = steps as f64 * run_scene.dt_s;
    let sample_s = run_scene.sample_every() as f64 * run_scene.dt_s;
    if window_s[1] >= run_end_s + sample_s {
        return Err(src.error(
            src.key_in_block(spec.id.span().start, "window_s"),
            format!(
                "stage `{}`: `window_s` = {window_s:?} ends after {run} end at {run_end_s} s \
                 (no sample lies past it); end the window at or before {run_end_s} s, or \
                 lengthen the run",
                spec.id.get_ref()
            ),
        ));
    }
    Ok(())
}
