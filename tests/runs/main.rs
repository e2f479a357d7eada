//! mpmcd as a user runs it: the command line, the shipped scripts, the scripting API
//! and its sandbox, checkpoints and resume, a full disk, and the Rust driver. One test binary; each
//! module is one subject.

#[path = "../common/mod.rs"]
mod common;

mod cli;
mod compaction;
mod docs_examples;
mod full_disk;
mod identity;
mod interrupt;
mod load_unload;
mod plan;
mod portable;
mod resume;
mod rust_driver;
mod sandbox;
mod scenes;
mod script_errors;
mod script_props;
