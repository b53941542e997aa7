//! stats.csv and summary.csv as typed rows, through serde and the `csv` crate: their columns are
//! the field names of [`GenerationStats`], [`SummaryRow`] and [`Figures`], written nowhere else.
//!
//! The csv crate reads a `#[serde(flatten)]` field but cannot write one (it would serialize a
//! map), so a row is written as a tuple of its parts under a header built from the same structs.

use std::fs::File;
use std::path::Path;

use anyhow::{Context, Result};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::ga::{Figures, GenerationStats};

/// One row of summary.csv: a generation's figures averaged over `replications` replications.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SummaryRow {
    pub generation: u32,
    #[serde(flatten)]
    pub figures: Figures,
    pub replications: u32,
}

/// The column names of a flat struct, as the csv crate writes its header.
pub fn columns<T: Serialize + Default>() -> Result<Vec<String>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(T::default())?;
    let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut r = csv::Reader::from_reader(bytes.as_slice());
    Ok(r.headers()?.iter().map(str::to_string).collect())
}

/// A CSV table's rows as tuples of their parts.
pub trait Row: DeserializeOwned {
    /// Column names in order.
    fn header() -> Result<Vec<String>>;
    /// Writes this row's fields to `w`, in header order.
    fn write<W: std::io::Write>(&self, w: &mut csv::Writer<W>) -> csv::Result<()>;
}

impl Row for GenerationStats {
    fn header() -> Result<Vec<String>> {
        Ok(["replication".to_string(), "generation".to_string()].into_iter().chain(columns::<Figures>()?).collect())
    }
    fn write<W: std::io::Write>(&self, w: &mut csv::Writer<W>) -> csv::Result<()> {
        w.serialize((self.replication, self.generation, &self.figures))
    }
}

impl Row for SummaryRow {
    fn header() -> Result<Vec<String>> {
        Ok(std::iter::once("generation".to_string()).chain(columns::<Figures>()?).chain(["replications".to_string()]).collect())
    }
    fn write<W: std::io::Write>(&self, w: &mut csv::Writer<W>) -> csv::Result<()> {
        w.serialize((self.generation, &self.figures, self.replications))
    }
}

/// Appends rows to a table file, each flushed at once (a run killed mid-way leaves whole rows).
pub struct Appender {
    writer: csv::Writer<File>,
    path: std::path::PathBuf,
}

impl Appender {
    /// Opens `path` (written by [`write`]) for appending.
    pub fn open(path: &Path) -> Result<Self> {
        let file = std::fs::OpenOptions::new().append(true).open(path).with_context(|| format!("opening {}", path.display()))?;
        Ok(Appender { writer: csv::WriterBuilder::new().has_headers(false).from_writer(file), path: path.to_path_buf() })
    }

    pub fn push<R: Row>(&mut self, row: &R) -> Result<()> {
        row.write(&mut self.writer).and_then(|()| Ok(self.writer.flush()?)).with_context(|| format!("writing {}", self.path.display()))
    }
}

/// The table as CSV text: header, then one line per row.
pub fn to_text<R: Row>(rows: &[R]) -> Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new());
    w.write_record(R::header()?)?;
    for r in rows {
        r.write(&mut w)?;
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("{e}"))
}

/// A table file's rows, its columns read by name (those added later, `hits` and `crashed`, may be
/// absent from older files); an error names the file, the line and what was wrong.
pub fn read<R: Row>(path: &Path) -> Result<Vec<R>> {
    let file = File::open(path).with_context(|| format!("reading {}", path.display()))?;
    let mut r = csv::Reader::from_reader(file);
    let rows = r.deserialize().map(|row| row.with_context(|| format!("{}", path.display()))).collect::<Result<Vec<R>>>()?;
    if rows.is_empty() {
        anyhow::bail!("{}: no rows (expected the columns {})", path.display(), R::header()?.join(","));
    }
    Ok(rows)
}

/// Per-generation means over replications: each figure's sum over `all` in order, over their number.
pub fn summary(all: &[&[GenerationStats]]) -> Vec<SummaryRow> {
    let generations = all.iter().map(|r| r.len()).min().unwrap_or(0);
    let n = all.len() as f64;
    (0..generations)
        .map(|g| {
            let mut figures = Figures::default();
            for r in all {
                let mut x = r[g].figures.clone();
                for (sum, v) in figures.each_mut().into_iter().zip(x.each_mut()) {
                    *sum += *v;
                }
            }
            figures.each_mut().into_iter().for_each(|v| *v /= n);
            SummaryRow { generation: g as u32, figures, replications: all.len() as u32 }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(replication: u32, generation: u32, x: f64) -> GenerationStats {
        GenerationStats { replication, generation, figures: Figures { fitness_max: x, mav_steps: 1000.0 * x, wall_s: 0.125, ..Default::default() } }
    }

    /// `Figures::each_mut` names every figure once, so the summary's mean misses none.
    #[test]
    fn each_figure_is_averaged() {
        let mut f = Figures::default();
        for (i, v) in f.each_mut().into_iter().enumerate() {
            *v = i as f64 + 1.0;
        }
        let values: Vec<f64> = serde_json::to_value(&f).unwrap().as_object().unwrap().values().map(|v| v.as_f64().unwrap()).collect();
        let mut sorted = values.clone();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(sorted, (1..=values.len()).map(|i| i as f64).collect::<Vec<_>>(), "every field set once: {values:?}");
    }

    #[test]
    fn rows_round_trip_through_their_files_and_the_headers_are_the_field_names() {
        let dir = std::env::temp_dir().join(format!("mavteam-table-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("stats.csv");
        let rows = vec![stats(0, 0, 1.5), stats(0, 1, -2.25)];
        std::fs::write(&path, to_text(&rows[..1]).unwrap()).unwrap();
        Appender::open(&path).unwrap().push(&rows[1]).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("replication,generation,fitness_max,fitness_mean,"), "{text}");
        assert!(text.lines().next().unwrap().ends_with(",mav_steps,wall_s"));
        assert_eq!(read::<GenerationStats>(&path).unwrap(), rows);

        let s = summary(&[&rows[..], &[stats(1, 0, 2.5), stats(1, 1, 0.25)]]);
        assert_eq!((s[0].figures.fitness_max, s[1].figures.fitness_max, s[0].figures.mav_steps, s[1].replications), (2.0, -1.0, 2000.0, 2));
        let spath = dir.join("summary.csv");
        std::fs::write(&spath, to_text(&s).unwrap()).unwrap();
        let head = std::fs::read_to_string(&spath).unwrap();
        assert!(head.starts_with("generation,fitness_max,") && head.lines().next().unwrap().ends_with(",wall_s,replications"), "{head}");
        assert_eq!(read::<SummaryRow>(&spath).unwrap(), s);
        // A wrong file says which, and what was expected; an older one without the later columns reads.
        let e = format!("{:#}", read::<SummaryRow>(&path).unwrap_err());
        assert!(e.contains("stats.csv") && e.contains("missing field `replications`"), "{e}");
        let old = dir.join("old.csv");
        std::fs::write(&old, "generation,fitness_max,fitness_mean,fitness_min,distance_mean,distance_min,energy_mean,success_pct_mean,success_pct_best,detonated,exited,out_of_energy,collided,survived,mav_steps,wall_s,replications\n3,1,0,-1,5,2,60,50,100,2,1,0,0,1,900,0.5,5\n").unwrap();
        let o = read::<SummaryRow>(&old).unwrap();
        assert_eq!((o[0].generation, o[0].figures.fitness_max, o[0].figures.crashed, o[0].figures.hits, o[0].replications), (3, 1.0, 0.0, 0.0, 5));
        std::fs::write(&path, text.replace("1.5,", "x,")).unwrap();
        let e = format!("{:#}", read::<GenerationStats>(&path).unwrap_err());
        assert!(e.contains("stats.csv") && e.contains("line: 2"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
