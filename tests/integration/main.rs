//! The integration tests, one module per file, built as one test binary: each separate binary
//! would instantiate the solver's generic code (`D = 2` and `3`) anew at the test profile's
//! `opt-level = 2`, and linking seventeen of them dominated CI's build.

mod architecture;
mod bodies;
mod box_body;
mod examples;
mod explicit_isph;
mod free_surface;
mod free_surface_detectors;
mod fuzz_scenes;
mod guards;
mod hard_cases;
mod jacobi_lag;
mod neighbour_search;
mod operators_mms;
mod plan;
mod polygon_body;
mod ppe_mms;
mod reproducible;
mod restart;
mod riemann_sph;
mod scene_errors;
mod semi_implicit_isph;
mod stl_body;
mod vtk_meshio;
mod walls;
mod wcsph;

/// The repository's scene `studies/scenes/<name>`, loaded and checked.
fn repository_scene(name: &str) -> exisph::config::Scene {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/scenes").join(name);
    exisph::config::Scene::from_file(&path).unwrap()
}
