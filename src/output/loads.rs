//! The force on every body over time, appended to `loads.csv` of a run: one row per body per
//! sample, `t,body,fx_pressure,fy_pressure[,fz_pressure],fx_viscous,…,fx,fy[,fz]` with `t` in
//! s and forces in N (per unit depth in 2D), bodies numbered as in the scene's `bodies`.

use super::{io_error, OutputError};
use crate::boundary::Load;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// An open `loads.csv`.
#[derive(Debug)]
pub struct LoadsCsv {
    path: PathBuf,
    writer: BufWriter<File>,
}

impl LoadsCsv {
    /// Creates `path` with the header for `dimension` 2 or 3.
    pub fn create(path: &Path, dimension: usize) -> Result<Self, OutputError> {
        let axes = &["x", "y", "z"][..dimension];
        let mut header = vec!["t".to_string(), "body".to_string()];
        for part in ["_pressure", "_viscous", ""] {
            header.extend(axes.iter().map(|a| format!("f{a}{part}")));
        }
        let mut writer = BufWriter::new(File::create(path).map_err(io_error(path, "create"))?);
        writeln!(writer, "{}", header.join(","))
            .and_then(|()| writer.flush())
            .map_err(io_error(path, "write the header of"))?;
        Ok(Self { path: path.to_path_buf(), writer })
    }

    /// Appends the loads at time `time` [s] (one row per body) and flushes, so a run that
    /// stops keeps every row written so far.
    pub fn append<const D: usize>(&mut self, time: f64, loads: &[Load<D>]) -> Result<(), OutputError> {
        let path = &self.path;
        for (body, load) in loads.iter().enumerate() {
            let values: Vec<String> = load
                .pressure
                .iter()
                .chain(load.viscous.iter())
                .chain(load.total().iter())
                .map(|v| format!("{v:e}"))
                .collect();
            writeln!(self.writer, "{time:e},{body},{}", values.join(",")).map_err(io_error(path, "append to"))?;
        }
        self.writer.flush().map_err(io_error(path, "flush"))
    }
}
