//! Writes the bundled `datasets/` with the recipes of
//! [`wheelvib_synth::bundled_datasets`] (the same as the `wheelvib synth` commands
//! listed in `datasets/README.md`). Usage:
//! `cargo run -p wheelvib-synth --example make_datasets -- datasets`

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use wheelvib_ingest::{write_columns, write_recording};
use wheelvib_synth::field::{FieldParams, synthesize_field};
use wheelvib_synth::{bundled_datasets, bundled_field_datasets, synthesize};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "datasets".into()));
    for d in bundled_datasets() {
        let chunk = synthesize(d.kind, &d.params)?;
        write_recording(&dir.join(d.file), &chunk)?;
        println!("{}: {} rows  ({})", d.file, chunk.len(), d.command);
    }
    for d in bundled_field_datasets() {
        let subject = std::fs::read_to_string(dir.join(d.subject))?;
        let params = wheelvib_model::Params::from_toml_str(&subject)?;
        let record = synthesize_field(&FieldParams {
            params,
            ..d.recipe.clone()
        })?;
        write_columns(&dir.join(d.file), &record.named())?;
        println!("{}: {} rows  ({})", d.file, record.t_s.len(), d.command);
    }
    Ok(())
}
