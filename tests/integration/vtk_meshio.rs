//! The VTK snapshots read back by real VTK readers: meshio (required on CI, where
//! `EXISPH_REQUIRE_MESHIO=1`) and, when its Python module is installed, VTK itself (the
//! reader ParaView uses).
//!
//! Without meshio the test prints "skipped: meshio not installed" to stderr and passes,
//! unless `EXISPH_REQUIRE_MESHIO=1`, when it fails. `EXISPH_PYTHON` names the Python
//! interpreter (default `python3`).

use exisph::output::{write_vtu, write_vtu_with, SnapshotOptions, SnapshotWriter};
use exisph::particles::{Flags, Kind, ParticleInit, Particles};
use exisph::Vector;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Reads a `.vtu` file, or every data set of a `.pvd` collection, with meshio and prints
/// JSON; floats are given as their IEEE-754 bit patterns so the comparison is exact.
const MESHIO_SCRIPT: &str = r#"
import json, os, sys
import xml.etree.ElementTree as ET
import numpy as np
import meshio

def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64).ravel().tolist()

def describe(path):
    m = meshio.read(path)
    pd = m.point_data
    return {
        "points_shape": list(m.points.shape),
        "points": bits(m.points),
        "cell_types": [c.type for c in m.cells],
        "cells": np.concatenate([c.data.ravel() for c in m.cells]).astype(np.int64).tolist(),
        "velocity_shape": list(pd["velocity"].shape),
        "velocity": bits(pd["velocity"]),
        "pressure": bits(pd["pressure"]),
        "density": bits(pd["density"]),
        "volume": bits(pd["volume"]),
        "mass": bits(pd["mass"]),
        "kind_dtype": str(pd["kind"].dtype),
        "kind": pd["kind"].astype(np.int64).ravel().tolist(),
        "flags_dtype": str(pd["flags"].dtype),
        "flags": pd["flags"].astype(np.int64).ravel().tolist(),
        "time": bits(m.field_data["TIME"]),
    }

path = sys.argv[1]
if path.endswith(".pvd"):
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.attrib["type"] == "Collection", root.attrib
    out = [
        {"timestep": float(d.attrib["timestep"]), "file": d.attrib["file"],
         "mesh": describe(os.path.join(os.path.dirname(path), d.attrib["file"]))}
        for d in root.find("Collection").findall("DataSet")
    ]
else:
    out = describe(path)
print(json.dumps(out))
"#;

/// Reads a `.vtu` file with VTK's own XML reader and prints JSON like the meshio script.
const VTK_SCRIPT: &str = r#"
import json, sys
import numpy as np
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader
from vtkmodules.util.numpy_support import vtk_to_numpy

errors = []
reader = vtkXMLUnstructuredGridReader()
reader.AddObserver("ErrorEvent", lambda obj, event: errors.append(event))
reader.SetFileName(sys.argv[1])
reader.Update()
grid = reader.GetOutput()
pd = grid.GetPointData()

def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64).ravel().tolist()

print(json.dumps({
    "errors": len(errors),
    "points": bits(vtk_to_numpy(grid.GetPoints().GetData())) if grid.GetNumberOfPoints() else [],
    "cell_types": sorted(set(grid.GetCellType(i) for i in range(grid.GetNumberOfCells()))),
    "cells": grid.GetNumberOfCells(),
    "velocity": bits(vtk_to_numpy(pd.GetArray("velocity"))),
    "pressure": bits(vtk_to_numpy(pd.GetArray("pressure"))),
    "kind": vtk_to_numpy(pd.GetArray("kind")).astype(np.int64).tolist(),
    "flags": vtk_to_numpy(pd.GetArray("flags")).astype(np.int64).tolist(),
    "time": bits(vtk_to_numpy(grid.GetFieldData().GetArray("TIME"))),
}))
"#;

fn python() -> String {
    std::env::var("EXISPH_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

/// Whether `python -c "import <module>"` succeeds.
fn has_module(module: &str) -> bool {
    Command::new(python())
        .args(["-c", &format!("import {module}")])
        .output()
        .map(|out| out.status.success())
        .unwrap_or(false)
}

/// Whether meshio can be used; panics when it cannot but `EXISPH_REQUIRE_MESHIO=1`.
fn meshio_available() -> bool {
    if has_module("meshio") {
        return true;
    }
    if std::env::var("EXISPH_REQUIRE_MESHIO").as_deref() == Ok("1") {
        panic!(
            "EXISPH_REQUIRE_MESHIO=1 but `{} -c \"import meshio\"` fails: install it with `pip install meshio` \
             (or set EXISPH_PYTHON to an interpreter that has it)",
            python()
        );
    }
    eprintln!("skipped: meshio not installed (`pip install meshio` to run this test; EXISPH_REQUIRE_MESHIO=1 makes it required)");
    false
}

/// Runs `script` on `path` and parses what it prints.
fn run_script(script: &str, path: &Path) -> Value {
    let out = Command::new(python()).arg("-c").arg(script).arg(path).output().expect("run python");
    assert!(out.status.success(), "reading {} failed:\n{}", path.display(), String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout).expect("UTF-8 output");
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("bad JSON from python ({e}): {stdout}"))
}

fn unique_dir(label: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("exisph-vtk-meshio-{label}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create test directory");
    dir
}

/// Removes a test directory unless `EXISPH_KEEP_TEST_OUTPUT` is set (to inspect the files).
fn remove(dir: &Path) {
    if std::env::var_os("EXISPH_KEEP_TEST_OUTPUT").is_some() {
        eprintln!("kept {}", dir.display());
    } else {
        let _ = std::fs::remove_dir_all(dir);
    }
}

fn bits(values: impl IntoIterator<Item = f64>) -> Vec<u64> {
    values.into_iter().map(f64::to_bits).collect()
}

fn as_u64s(value: &Value) -> Vec<u64> {
    value.as_array().expect("array").iter().map(|v| v.as_u64().expect("u64")).collect()
}

fn as_i64s(value: &Value) -> Vec<i64> {
    value.as_array().expect("array").iter().map(|v| v.as_i64().expect("i64")).collect()
}

/// A vector as three components, zero-padded as the writer does.
fn padded<const D: usize>(v: &Vector<D>) -> [f64; 3] {
    std::array::from_fn(|a| if a < D { v[a] } else { 0.0 })
}

/// Asserts that what meshio read equals `particles` at `time`, bit for bit.
fn assert_meshio_matches<const D: usize>(read: &Value, particles: &Particles<D>, time: f64) {
    let n = particles.len() as u64;
    assert_eq!(read["points_shape"], serde_json::json!([n, 3]));
    assert_eq!(as_u64s(&read["points"]), bits(particles.position.iter().flat_map(padded)));
    assert_eq!(read["cell_types"], serde_json::json!(["vertex"]));
    assert_eq!(as_i64s(&read["cells"]), (0..n as i64).collect::<Vec<_>>());
    assert_eq!(read["velocity_shape"], serde_json::json!([n, 3]));
    assert_eq!(as_u64s(&read["velocity"]), bits(particles.velocity.iter().flat_map(padded)));
    assert_eq!(as_u64s(&read["pressure"]), bits(particles.pressure.iter().copied()));
    assert_eq!(as_u64s(&read["density"]), bits(particles.density.iter().copied()));
    assert_eq!(as_u64s(&read["volume"]), bits(particles.volume.iter().copied()));
    assert_eq!(as_u64s(&read["mass"]), bits(particles.mass.iter().copied()));
    assert_eq!(read["kind_dtype"], "int32");
    let kinds: Vec<i64> = (0..particles.len()).map(|i| particles.kind(i) as i64).collect();
    assert_eq!(as_i64s(&read["kind"]), kinds);
    assert_eq!(read["flags_dtype"], "uint8");
    assert_eq!(as_i64s(&read["flags"]), particles.flags.iter().map(|f| i64::from(f.bits())).collect::<Vec<_>>());
    assert_eq!(as_u64s(&read["time"]), bits([time]));
}

/// With VTK's Python module installed, the same file read by VTK's own reader.
fn check_with_vtk<const D: usize>(path: &Path, particles: &Particles<D>, time: f64) {
    if !has_module("vtkmodules.vtkIOXML") {
        eprintln!("note: VTK's Python module is not installed; {} checked with meshio only", path.display());
        return;
    }
    let read = run_script(VTK_SCRIPT, path);
    assert_eq!(read["errors"], 0, "VTK reported errors reading {}", path.display());
    assert_eq!(read["cells"], particles.len() as u64);
    if !particles.is_empty() {
        assert_eq!(read["cell_types"], serde_json::json!([1]));
    }
    assert_eq!(as_u64s(&read["points"]), bits(particles.position.iter().flat_map(padded)));
    assert_eq!(as_u64s(&read["velocity"]), bits(particles.velocity.iter().flat_map(padded)));
    assert_eq!(as_u64s(&read["pressure"]), bits(particles.pressure.iter().copied()));
    let kinds: Vec<i64> = (0..particles.len()).map(|i| particles.kind(i) as i64).collect();
    assert_eq!(as_i64s(&read["kind"]), kinds);
    assert_eq!(as_i64s(&read["flags"]), particles.flags.iter().map(|f| i64::from(f.bits())).collect::<Vec<_>>());
    assert_eq!(as_u64s(&read["time"]), bits([time]));
}

/// Particles of every kind on a small lattice, with values that only an exact writer
/// reproduces (non-terminating binary fractions, a subnormal, −0, NaN, infinity).
fn particle_set<const D: usize>(per_axis: usize) -> Particles<D> {
    let mut particles = Particles::<D>::new();
    let total = per_axis.pow(D as u32);
    for index in 0..total {
        let mut position = Vector::<D>::zeros();
        let mut rest = index;
        for a in 0..D {
            position[a] = 0.1 * (rest % per_axis) as f64 + 0.05 + 1e-9 * a as f64;
            rest /= per_axis;
        }
        let velocity = Vector::<D>::from_fn(|a, _| (a as f64 + 1.0) * position[a] - 1.0 / 3.0);
        let pressure = 2.0 * position[0] + 1.0 + position[D - 1] * 7.3e4;
        // Kinds must be stored in order: fluid, then wall, buffer and ghost in quarters.
        let kind = Kind::ALL[(4 * index / total).min(3)];
        let init =
            ParticleInit { position, velocity, mass: 1000.0 * 0.001_f64.powi(D as i32), density: 998.2, pressure };
        particles.push(kind, init).expect("push particle");
    }
    particles.pressure[1] = f64::NAN;
    particles.pressure[2] = -0.0;
    particles.pressure[3] = 5e-324;
    particles.velocity[4][0] = f64::INFINITY;
    particles.density[5] = 0.1 + 0.2;
    particles.flags[0].insert(Flags::FREE_SURFACE);
    particles.flags[6].insert(Flags::FREE_SURFACE);
    particles.flags[6].insert(Flags::ISOLATED);
    particles
}

#[test]
fn meshio_reads_2d_snapshots_and_their_collection() {
    if !meshio_available() {
        return;
    }
    let dir = unique_dir("2d");
    let particles = particle_set::<2>(6);
    assert!(Kind::ALL.iter().all(|&k| particles.count(k) > 0));
    let mut writer = SnapshotWriter::new(&dir).expect("snapshot directory");
    let times = [0.0, 0.1 + 0.2];
    let mut moved = particles.clone();
    let fluid = moved.range(Kind::Fluid);
    for p in &mut moved.position[fluid] {
        p[1] += 0.01;
    }
    let first = writer.write(&particles, times[0]).expect("first snapshot");
    writer.write(&moved, times[1]).expect("second snapshot");

    let read = run_script(MESHIO_SCRIPT, &first);
    assert_meshio_matches(&read, &particles, times[0]);

    let collection = run_script(MESHIO_SCRIPT, writer.collection_path());
    let datasets = collection.as_array().expect("list of data sets");
    assert_eq!(datasets.len(), 2);
    for (k, (dataset, snapshot)) in datasets.iter().zip([&particles, &moved]).enumerate() {
        assert_eq!(dataset["file"], format!("snapshot_{k:06}.vtu"));
        assert_eq!(dataset["timestep"].as_f64().unwrap().to_bits(), times[k].to_bits());
        assert_meshio_matches(&dataset["mesh"], snapshot, times[k]);
    }
    check_with_vtk(&first, &particles, times[0]);
    remove(&dir);
}

#[test]
fn meshio_reads_3d_and_empty_snapshots() {
    if !meshio_available() {
        return;
    }
    let dir = unique_dir("3d");
    let particles = particle_set::<3>(4);
    let path = dir.join("particles_3d.vtu");
    write_vtu(&path, &particles, 1.25).expect("3D snapshot");
    let read = run_script(MESHIO_SCRIPT, &path);
    assert_meshio_matches(&read, &particles, 1.25);
    check_with_vtk(&path, &particles, 1.25);

    let empty = Particles::<3>::new();
    let path = dir.join("empty.vtu");
    write_vtu(&path, &empty, 0.0).expect("empty snapshot");
    check_with_vtk(&path, &empty, 0.0);
    remove(&dir);
}

#[test]
fn meshio_reads_compressed_snapshots_and_snapshots_without_ghosts() {
    if !meshio_available() {
        return;
    }
    let dir = unique_dir("options");
    let particles = particle_set::<2>(6);
    let mut without_ghosts = particles.clone();
    without_ghosts.clear_ghosts();
    for (label, options, expected) in [
        ("compressed", SnapshotOptions { ghosts: true, compress: true }, &particles),
        ("no_ghosts", SnapshotOptions { ghosts: false, compress: false }, &without_ghosts),
        ("both", SnapshotOptions { ghosts: false, compress: true }, &without_ghosts),
    ] {
        let path = dir.join(format!("{label}.vtu"));
        write_vtu_with(&path, &particles, 0.5, options).expect("snapshot");
        let read = run_script(MESHIO_SCRIPT, &path);
        assert_meshio_matches(&read, expected, 0.5);
        check_with_vtk(&path, expected, 0.5);
    }
    let plain = std::fs::metadata(dir.join("no_ghosts.vtu")).unwrap().len();
    let compressed = std::fs::metadata(dir.join("both.vtu")).unwrap().len();
    assert!(compressed < plain, "compressed {compressed} bytes, plain {plain}");
    remove(&dir);
}
