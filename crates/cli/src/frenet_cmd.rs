//! `frenetshift frenet`: transform a CSV of points along a reference path from a CSV.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use frenet::{Point2, ReferencePath};

use common::write_atomic;

use crate::io::read_columns;

/// Arguments of `frenetshift frenet`.
#[derive(Debug, Args)]
pub struct FrenetArgs {
    /// Reference path polyline: CSV with columns `x,y` (city frame, metres, driving order).
    #[arg(long)]
    path: PathBuf,
    /// Points: CSV with columns `x,y`, or `s,d` with `--inverse`.
    #[arg(long)]
    points: PathBuf,
    /// Frenét → city instead of city → Frenét.
    #[arg(long)]
    inverse: bool,
    /// Output CSV (`s,d,status`, or `x,y` with `--inverse`), one row per input row,
    /// written atomically; standard output if absent.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs the command.
pub fn run(args: &FrenetArgs) -> Result<()> {
    let vertices: Vec<Point2> = read_columns(&args.path, "x", "y")?
        .into_iter()
        .map(|(x, y)| Point2::new(x, y))
        .collect();
    let path = ReferencePath::new(&vertices)
        .with_context(|| format!("{}: bad reference path", args.path.display()))?;
    let points_file = args.points.display();
    let mut text = String::new();
    if args.inverse {
        let sd = read_columns(&args.points, "s", "d")?;
        let points = path
            .to_city_trajectory(&sd)
            .with_context(|| format!("{points_file}: cannot transform"))?;
        text.push_str("x,y\n");
        for p in points {
            // `+ 0.0` prints a negative zero as 0.
            let _ = writeln!(text, "{},{}", p.x + 0.0, p.y + 0.0);
        }
    } else {
        let points: Vec<Point2> = read_columns(&args.points, "x", "y")?
            .into_iter()
            .map(|(x, y)| Point2::new(x, y))
            .collect();
        let frenet = path
            .to_frenet_trajectory(&points)
            .with_context(|| format!("{points_file}: cannot transform"))?;
        text.push_str("s,d,status\n");
        for f in frenet {
            let _ = writeln!(text, "{},{},{}", f.s + 0.0, f.d + 0.0, f.status.as_str());
        }
    }
    match &args.out {
        Some(out) => Ok(write_atomic(out, text.as_bytes())?),
        None => {
            out!("{text}");
            Ok(())
        }
    }
}
