//! File helpers shared by the subcommands: numeric CSV columns.

use std::path::Path;

use anyhow::{Context, Result, bail};

/// Reads two named numeric columns from a CSV file with a header row. Every value
/// must be a finite number within ±[`frenet::MAX_ABS_COORD_M`]; errors name the
/// file, the line and the column.
pub fn read_columns(path: &Path, a: &str, b: &str) -> Result<Vec<(f64, f64)>> {
    let file = path.display();
    scene::dataset::check_input_file(path).with_context(|| format!("cannot open {file}"))?;
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .with_context(|| format!("cannot open {file}"))?;
    let header = reader
        .headers()
        .with_context(|| format!("{file} line 1: cannot read the header"))?
        .clone();
    let find = |name: &str| {
        header.iter().position(|h| h == name).with_context(|| {
            let found: Vec<&str> = header.iter().collect();
            format!(
                "{file} line 1: missing column '{name}' (header: {})",
                found.join(",")
            )
        })
    };
    let (ia, ib) = (find(a)?, find(b)?);
    let mut out = Vec::new();
    for record in reader.records() {
        let record = record.with_context(|| format!("{file}: malformed CSV"))?;
        let line = record.position().map_or(0, csv::Position::line);
        let value = |index: usize, name: &str| -> Result<f64> {
            let Some(text) = record.get(index) else {
                bail!("{file} line {line}: missing value for column '{name}'");
            };
            match text.parse::<f64>() {
                Ok(v) if v.abs() <= frenet::MAX_ABS_COORD_M => Ok(v),
                _ => bail!(
                    "{file} line {line}: column '{name}': '{text}' is not a finite number within ±1e9"
                ),
            }
        };
        out.push((value(ia, a)?, value(ib, b)?));
    }
    Ok(out)
}
