//! The report and export: what the store holds, read back and written out for people and other
//! tools. [`report`] writes Markdown and figures of studies (`whirl report`), [`export`] writes a
//! run's checkpoints as VTK files for ParaView (`whirl export`), and [`plot`] draws the figures
//! (PNG with an SVG twin, GIF animations) for the report and the command line. It only reads the
//! store, stands on the workflow, the store and the physics, and names nothing of the command
//! line.

pub mod export;
pub mod plot;
pub mod report;
