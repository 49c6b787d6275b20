//! VTK XML snapshots: one UnstructuredGrid (`.vtu`) per snapshot and a ParaView
//! collection (`.pvd`) of them.
//!
//! Each particle of every kind (fluid, wall, buffer, ghost) is a `VTK_VERTEX` cell. Points
//! always have three components (z = 0 in 2D) and the point data are
//!
//! | array | type | components |
//! |---|---|---|
//! | `velocity` | Float64 | 3 (zero-padded below 3D) |
//! | `pressure`, `density`, `volume`, `mass` | Float64 | 1 |
//! | `kind` | Int32 | 1: `Kind as u8` (0 fluid, 1 wall, 2 buffer, 3 ghost) |
//! | `flags` | UInt8 | 1: the [`Flags`](crate::particles::Flags) bits |
//! | `id` | UInt32 | 1: the particle's stable id ([`Particles::id`]) |
//!
//! with the simulated time as the field-data array `TIME`. [`SnapshotOptions`] leaves the
//! ghosts out and compresses the arrays with zlib (`compressor="vtkZLibDataCompressor"`, one
//! block per array, its header `[1, n, n, compressed n]` encoded on its own as VTK does).
//!
//! Arrays are written inline as base64-encoded little-endian binary (`format="binary"`,
//! `header_type="UInt64"`, the byte-count header encoded separately from the data, as VTK
//! itself writes it). This is exact for every `f64` (NaN and infinities included, which
//! VTK's ASCII parser rejects), and both VTK/ParaView and meshio read it.

use super::{create_dir, write_file_atomically, OutputError};
use crate::particles::{Kind, Particles};
use base64::engine::general_purpose::STANDARD;
use base64::Engine as _;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// `VTK_VERTEX`, the cell type of a single point.
const VTK_VERTEX: u8 = 1;

/// What a snapshot holds and how it is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SnapshotOptions {
    /// Whether the ghost particles are written (they are rebuilt every step from the fluid).
    pub ghosts: bool,
    /// Whether the arrays are zlib-compressed.
    pub compress: bool,
}

impl Default for SnapshotOptions {
    fn default() -> Self {
        Self { ghosts: true, compress: false }
    }
}

/// Writes `particles` at simulated time `time` [s] as a VTK XML UnstructuredGrid.
pub fn write_vtu<const D: usize>(path: &Path, particles: &Particles<D>, time: f64) -> Result<(), OutputError> {
    write_vtu_with(path, particles, time, SnapshotOptions::default())
}

/// [`write_vtu`] with `options`.
pub fn write_vtu_with<const D: usize>(
    path: &Path,
    particles: &Particles<D>,
    time: f64,
    options: SnapshotOptions,
) -> Result<(), OutputError> {
    write_file_atomically(path, |w| write_vtu_to(w, particles, time, options))
}

fn write_vtu_to<const D: usize>(
    w: &mut impl Write,
    particles: &Particles<D>,
    time: f64,
    options: SnapshotOptions,
) -> io::Result<()> {
    let n = if options.ghosts { particles.len() } else { particles.range(Kind::Ghost).start };
    let data_array = |w: &mut _, t: &str, name: &str, c: Option<usize>, tuples: Option<usize>, bytes: &[u8]| {
        data_array(w, t, name, c, tuples, bytes, options.compress)
    };
    let padded = |v: &crate::domain::Vector<D>| -> [f64; 3] { std::array::from_fn(|a| if a < D { v[a] } else { 0.0 }) };

    writeln!(w, r#"<?xml version="1.0"?>"#)?;
    let compressor = if options.compress { r#" compressor="vtkZLibDataCompressor""# } else { "" };
    writeln!(
        w,
        r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64"{compressor}>"#
    )?;
    writeln!(w, "  <UnstructuredGrid>")?;
    writeln!(w, "    <FieldData>")?;
    data_array(w, "Float64", "TIME", None, Some(1), &time.to_le_bytes())?;
    writeln!(w, "    </FieldData>")?;
    writeln!(w, r#"    <Piece NumberOfPoints="{n}" NumberOfCells="{n}">"#)?;

    writeln!(w, r#"      <PointData Scalars="pressure" Vectors="velocity">"#)?;
    let velocity = f64_bytes(particles.velocity[..n].iter().flat_map(padded));
    data_array(w, "Float64", "velocity", Some(3), None, &velocity)?;
    for (name, values) in [
        ("pressure", &particles.pressure),
        ("density", &particles.density),
        ("volume", &particles.volume),
        ("mass", &particles.mass),
    ] {
        data_array(w, "Float64", name, None, None, &f64_bytes(values[..n].iter().copied()))?;
    }
    let mut kind = Vec::with_capacity(4 * n);
    for k in Kind::ALL {
        for _ in particles.range(k).take_while(|&i| i < n) {
            kind.extend_from_slice(&i32::from(k as u8).to_le_bytes());
        }
    }
    data_array(w, "Int32", "kind", None, None, &kind)?;
    let flags: Vec<u8> = particles.flags[..n].iter().map(|f| f.bits()).collect();
    data_array(w, "UInt8", "flags", None, None, &flags)?;
    let ids: Vec<u8> = particles.id[..n].iter().flat_map(|id| id.to_le_bytes()).collect();
    data_array(w, "UInt32", "id", None, None, &ids)?;
    writeln!(w, "      </PointData>")?;

    writeln!(w, "      <Points>")?;
    let points = f64_bytes(particles.position[..n].iter().flat_map(padded));
    data_array(w, "Float64", "Points", Some(3), None, &points)?;
    writeln!(w, "      </Points>")?;

    writeln!(w, "      <Cells>")?;
    let connectivity: Vec<u8> = (0..n as i64).flat_map(i64::to_le_bytes).collect();
    data_array(w, "Int64", "connectivity", None, None, &connectivity)?;
    let offsets: Vec<u8> = (1..=n as i64).flat_map(i64::to_le_bytes).collect();
    data_array(w, "Int64", "offsets", None, None, &offsets)?;
    data_array(w, "UInt8", "types", None, None, &vec![VTK_VERTEX; n])?;
    writeln!(w, "      </Cells>")?;

    writeln!(w, "    </Piece>")?;
    writeln!(w, "  </UnstructuredGrid>")?;
    writeln!(w, "</VTKFile>")
}

fn f64_bytes(values: impl Iterator<Item = f64>) -> Vec<u8> {
    values.flat_map(f64::to_le_bytes).collect()
}

/// One inline binary `DataArray`: the UInt64 byte count and the little-endian data, each
/// base64-encoded on its own; compressed, the header `[1, n, n, compressed n]` and the zlib
/// stream of the data.
fn data_array(
    w: &mut impl Write,
    vtk_type: &str,
    name: &str,
    components: Option<usize>,
    tuples: Option<usize>,
    bytes: &[u8],
    compress: bool,
) -> io::Result<()> {
    write!(w, r#"        <DataArray type="{vtk_type}" Name="{name}""#)?;
    if let Some(c) = components {
        write!(w, r#" NumberOfComponents="{c}""#)?;
    }
    if let Some(t) = tuples {
        write!(w, r#" NumberOfTuples="{t}""#)?;
    }
    write!(w, r#" format="binary">"#)?;
    let encoded = if compress {
        let mut zlib = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
        zlib.write_all(bytes)?;
        let compressed = zlib.finish()?;
        let n = bytes.len() as u64;
        let header: Vec<u8> = [1, n, n, compressed.len() as u64].iter().flat_map(|v| v.to_le_bytes()).collect();
        STANDARD.encode(header) + &STANDARD.encode(compressed)
    } else {
        STANDARD.encode((bytes.len() as u64).to_le_bytes()) + &STANDARD.encode(bytes)
    };
    w.write_all(encoded.as_bytes())?;
    writeln!(w, "</DataArray>")
}

/// Escapes text for an XML attribute value in double quotes.
fn xml_attribute(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

/// A ParaView collection (`.pvd`): the snapshot files of a run with their times.
#[derive(Debug, Clone, PartialEq)]
pub struct PvdCollection {
    path: PathBuf,
    entries: Vec<(f64, String)>,
}

impl PvdCollection {
    /// An empty collection to be written at `path`; nothing is written yet.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        Self { path: path.into(), entries: Vec::new() }
    }

    /// Where the collection is written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The `(time, file)` entries, in the order pushed.
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }

    /// Adds a data set at simulated time `time` [s]; `file` is relative to the directory of
    /// the `.pvd` file (use `/` as separator).
    pub fn push(&mut self, time: f64, file: impl Into<String>) {
        self.entries.push((time, file.into()));
    }

    /// Writes (or rewrites) the whole collection.
    pub fn write(&self) -> Result<(), OutputError> {
        write_file_atomically(&self.path, |w| {
            writeln!(w, r#"<?xml version="1.0"?>"#)?;
            writeln!(w, r#"<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">"#)?;
            writeln!(w, "  <Collection>")?;
            for (time, file) in &self.entries {
                writeln!(w, r#"    <DataSet timestep="{time}" group="" part="0" file="{}"/>"#, xml_attribute(file))?;
            }
            writeln!(w, "  </Collection>")?;
            writeln!(w, "</VTKFile>")
        })
    }
}

/// Writes numbered snapshots `snapshot_000000.vtu`, `snapshot_000001.vtu`, … into one
/// directory and keeps `snapshots.pvd` there up to date after each one.
#[derive(Debug, Clone)]
pub struct SnapshotWriter {
    dir: PathBuf,
    collection: PvdCollection,
    options: SnapshotOptions,
}

impl SnapshotWriter {
    /// The collection file's name inside the directory.
    pub const COLLECTION: &'static str = "snapshots.pvd";

    /// Creates `dir` (and its parents) if needed and writes an empty collection there.
    pub fn new(dir: &Path) -> Result<Self, OutputError> {
        create_dir(dir)?;
        let collection = PvdCollection::new(dir.join(Self::COLLECTION));
        collection.write()?;
        Ok(Self { dir: dir.to_path_buf(), collection, options: SnapshotOptions::default() })
    }

    /// The same writer with `options` for its snapshots.
    pub fn with_options(self, options: SnapshotOptions) -> Self {
        Self { options, ..self }
    }

    /// The directory written to.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The `.pvd` collection file.
    pub fn collection_path(&self) -> &Path {
        self.collection.path()
    }

    /// The collection so far.
    pub fn collection(&self) -> &PvdCollection {
        &self.collection
    }

    /// Number of snapshots written.
    pub fn count(&self) -> usize {
        self.collection.entries().len()
    }

    /// Writes the next snapshot at simulated time `time` [s], rewrites the collection and
    /// returns the snapshot's path.
    pub fn write<const D: usize>(&mut self, particles: &Particles<D>, time: f64) -> Result<PathBuf, OutputError> {
        let name = format!("snapshot_{:06}.vtu", self.count());
        let path = self.dir.join(&name);
        write_vtu_with(&path, particles, time, self.options)?;
        self.collection.push(time, name);
        self.collection.write()?;
        Ok(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Vector;
    use crate::output::test_dir;
    use crate::particles::{Flags, ParticleInit};

    /// Decodes standard padded base64 (test helper).
    fn decode(text: &str) -> Vec<u8> {
        STANDARD.decode(text).expect("valid base64")
    }

    /// The decoded data bytes of the `DataArray` named `name` in a file we wrote.
    fn array_bytes(xml: &str, name: &str) -> Vec<u8> {
        let start = xml.find(&format!(r#"Name="{name}""#)).expect("array present");
        let text = &xml[start..];
        let text = &text[text.find('>').unwrap() + 1..text.find("</DataArray>").unwrap()];
        // The 8-byte header encodes to 12 characters on its own.
        let (header, data) = text.split_at(12);
        let bytes = decode(data);
        assert_eq!(u64::from_le_bytes(decode(header).try_into().unwrap()), bytes.len() as u64);
        bytes
    }

    fn particles_2d() -> Particles<2> {
        let mut p = Particles::<2>::new();
        let init = |x: f64, pressure: f64| ParticleInit {
            position: Vector::<2>::new(x, -x),
            velocity: Vector::<2>::new(1.0 + x, 2.0),
            mass: 0.1,
            density: 1000.0,
            pressure,
        };
        p.push(Kind::Fluid, init(0.1, 1.5)).unwrap();
        p.push(Kind::Fluid, init(0.2, f64::NAN)).unwrap();
        p.push(Kind::Wall, init(0.3, 3.0)).unwrap();
        p.push(Kind::Ghost, init(0.4, 4.0)).unwrap();
        p.flags[1].insert(Flags::FREE_SURFACE);
        p
    }

    #[test]
    fn vtu_holds_every_particle_with_its_values() {
        let dir = test_dir::unique("vtu");
        let path = dir.join("p.vtu");
        let p = particles_2d();
        write_vtu(&path, &p, 0.25).unwrap();
        let xml = std::fs::read_to_string(&path).unwrap();
        assert!(xml.contains(r#"<Piece NumberOfPoints="4" NumberOfCells="4">"#), "{xml}");
        assert_eq!(xml.matches("<DataArray").count(), 1 + 8 + 1 + 3);
        let ids: Vec<u32> =
            array_bytes(&xml, "id").chunks(4).map(|c| u32::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(ids, [0, 1, 2, 3]);

        let f64s = |name| -> Vec<f64> {
            array_bytes(&xml, name).chunks(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect()
        };
        assert_eq!(f64s("TIME"), [0.25]);
        let points = f64s("Points");
        assert_eq!(points.len(), 12);
        assert_eq!(&points[3..6], &[0.2, -0.2, 0.0]);
        let velocity = f64s("velocity");
        assert_eq!(&velocity[9..12], &[1.4, 2.0, 0.0]);
        let pressure = f64s("pressure");
        assert_eq!(pressure[0], 1.5);
        assert!(pressure[1].is_nan());
        assert_eq!(f64s("volume")[3], 0.1 / 1000.0);
        let kind: Vec<i32> =
            array_bytes(&xml, "kind").chunks(4).map(|c| i32::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(kind, [0, 0, 1, 3]);
        assert_eq!(array_bytes(&xml, "flags"), [0, Flags::FREE_SURFACE.bits(), 0, 0]);
        assert_eq!(array_bytes(&xml, "types"), [VTK_VERTEX; 4]);
        let offsets: Vec<i64> =
            array_bytes(&xml, "offsets").chunks(8).map(|c| i64::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(offsets, [1, 2, 3, 4]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn vtu_of_no_particles_is_valid_and_3d_keeps_z() {
        let dir = test_dir::unique("vtu-3d");
        let empty = dir.join("empty.vtu");
        write_vtu(&empty, &Particles::<3>::new(), 0.0).unwrap();
        let xml = std::fs::read_to_string(&empty).unwrap();
        assert!(xml.contains(r#"NumberOfPoints="0" NumberOfCells="0""#));
        assert!(array_bytes(&xml, "Points").is_empty());

        let mut p = Particles::<3>::new();
        let init = ParticleInit {
            position: Vector::<3>::new(1.0, 2.0, 3.0),
            velocity: Vector::<3>::new(4.0, 5.0, 6.0),
            mass: 1.0,
            density: 1.0,
            pressure: 0.0,
        };
        p.push(Kind::Buffer, init).unwrap();
        let path = dir.join("one.vtu");
        write_vtu(&path, &p, 1.0).unwrap();
        let xml = std::fs::read_to_string(&path).unwrap();
        let points: Vec<f64> =
            array_bytes(&xml, "Points").chunks(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(points, [1.0, 2.0, 3.0]);
        assert_eq!(array_bytes(&xml, "kind"), 2i32.to_le_bytes());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn snapshot_writer_numbers_files_and_keeps_the_collection() {
        let dir = test_dir::unique("pvd").join("nested");
        let mut writer = SnapshotWriter::new(&dir).unwrap();
        let pvd = std::fs::read_to_string(writer.collection_path()).unwrap();
        assert!(pvd.contains("<Collection>") && !pvd.contains("<DataSet"), "{pvd}");

        let p = particles_2d();
        let first = writer.write(&p, 0.0).unwrap();
        let second = writer.write(&p, 0.1).unwrap();
        assert_eq!(first, dir.join("snapshot_000000.vtu"));
        assert_eq!(second, dir.join("snapshot_000001.vtu"));
        assert!(first.exists() && second.exists());
        assert_eq!(writer.count(), 2);
        let pvd = std::fs::read_to_string(dir.join(SnapshotWriter::COLLECTION)).unwrap();
        assert!(pvd.contains(r#"type="Collection""#));
        assert!(pvd.contains(r#"<DataSet timestep="0" group="" part="0" file="snapshot_000000.vtu"/>"#), "{pvd}");
        assert!(pvd.contains(r#"<DataSet timestep="0.1" group="" part="0" file="snapshot_000001.vtu"/>"#), "{pvd}");
        assert_eq!(pvd.matches("<DataSet").count(), 2);
        let _ = std::fs::remove_dir_all(dir.parent().unwrap());
    }

    #[test]
    fn pvd_escapes_file_names() {
        let dir = test_dir::unique("pvd-escape");
        let mut c = PvdCollection::new(dir.join("c.pvd"));
        c.push(1.5, "a&b\"<c>.vtu");
        c.write().unwrap();
        let pvd = std::fs::read_to_string(c.path()).unwrap();
        assert!(pvd.contains(r#"file="a&amp;b&quot;&lt;c&gt;.vtu""#), "{pvd}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn unwritable_snapshot_is_an_error_naming_the_file() {
        let dir = test_dir::unique("vtu-fail");
        let blocker = dir.join("file");
        std::fs::write(&blocker, "not a directory").unwrap();
        let err = SnapshotWriter::new(&blocker.join("sub")).unwrap_err();
        assert!(err.to_string().contains("sub"), "{err}");
        let err = write_vtu(&blocker.join("x.vtu"), &particles_2d(), 0.0).unwrap_err();
        assert!(err.path().ends_with("x.vtu.tmp"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
