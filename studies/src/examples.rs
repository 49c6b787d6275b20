//! `study examples`: every scene of `studies/scenes/examples/` (a user's own case: shapes,
//! expressions, polygon and STL walls), run and pictured. Each run's particles are drawn at the
//! example's picture time (`<name>.png`, fluid in blue, the walls' and bodies' ghosts in grey;
//! 3D seen from above), and `table.csv` gives what each cost: particles, steps, wall time,
//! particle-steps per second and wall put-backs. The pictures in the README are this study's
//! `--quick` run.

use crate::common::{run_scene, scene};
use crate::CommonArgs;
use anyhow::Result;
use exisph::particles::Kind;
use exisph::runner::Observer;
use exisph::simulation::{Simulation, StepInfo};
use exisph_analysis::plot::{scatter_plot, ScatterPlotOptions, XySeries};
use exisph_analysis::table::{Cell, Table};
use std::path::Path;

/// An example: its scene file, the Δx and end of its `--quick` run (the size its test runs at)
/// and the time of its picture [s].
struct Example {
    file: &'static str,
    quick_dx: f64,
    quick_end: f64,
    picture_at: f64,
}

const EXAMPLES: &[Example] = &[
    Example { file: "drop_linear_velocity.toml", quick_dx: 0.025, quick_end: 0.0076, picture_at: 0.0076 },
    Example { file: "column_with_hole.toml", quick_dx: 0.02, quick_end: 0.25, picture_at: 0.15 },
    Example { file: "tank_shaken.toml", quick_dx: 0.025, quick_end: 2.0, picture_at: 2.0 },
    Example { file: "sloped_beach.toml", quick_dx: 0.025, quick_end: 1.2, picture_at: 0.8 },
    Example { file: "l_tank.toml", quick_dx: 0.025, quick_end: 1.2, picture_at: 0.5 },
    Example { file: "dam_break_pier.toml", quick_dx: 0.04, quick_end: 0.5, picture_at: 0.45 },
];

/// The fluid and ghost positions (x and the last axis in 2D, x and y in 3D) at the first step
/// at or after `at`; in 3D only the ghosts inside the domain (the bodies'), since the walls'
/// would cover the view from above.
struct Picture {
    at: f64,
    taken: Option<(f64, [XySeries; 2])>,
}

impl<const D: usize> Observer<D> for Picture {
    fn step(&mut self, simulation: &Simulation<D>, info: &StepInfo) {
        if self.taken.is_some() || info.time < self.at * (1.0 - 1e-9) {
            return;
        }
        let p = &simulation.world.particles;
        let across = if D == 3 { 1 } else { D - 1 };
        let domain = &simulation.world.domain;
        let shown = |x: &&exisph::domain::Vector<D>| D == 2 || domain.contains(x);
        let group = |label: &str, kind: Kind| {
            let points: Vec<(f64, f64)> =
                p.position[p.range(kind)].iter().filter(shown).map(|x| (x[0], x[across])).collect();
            XySeries::from_points(label, &points)
        };
        // In 3D the bodies' ghosts on top of the fluid seen from above, in 2D the fluid on top.
        let (fluid, ghosts) = (group("fluid", Kind::Fluid), group("ghosts", Kind::Ghost));
        self.taken = Some((info.time, if D == 3 { [fluid, ghosts] } else { [ghosts, fluid] }));
    }
}

pub fn run(args: &CommonArgs) -> Result<()> {
    let dir = args.results.join("examples");
    std::fs::create_dir_all(&dir)?;
    let mut table = Table::new([
        "example",
        "dimension",
        "dx",
        "particles",
        "t_end",
        "steps",
        "wall_s",
        "Mparticle_steps_per_s",
        "wall_put_backs",
        "picture_t",
    ]);
    for example in EXAMPLES {
        let mut s = scene(&format!("examples/{}", example.file))?;
        if args.quick {
            s.resolution.dx = example.quick_dx;
            s.time.end = example.quick_end;
            s.validate()?;
        }
        let name = example.file.trim_end_matches(".toml");
        let mut picture = Picture { at: example.picture_at.min(s.time.end), taken: None };
        let summary = match s.dimension {
            2 => run_scene::<2>(&s, &dir.join(name), name, &mut picture)?.summary,
            _ => run_scene::<3>(&s, &dir.join(name), name, &mut picture)?.summary,
        };
        let picture_t = match picture.taken {
            Some((t, groups)) => {
                draw(&dir, name, t, &groups, s.dimension)?;
                Cell::fixed(t, 3)
            }
            None => Cell::Text("–".into()),
        };
        table.push_row(vec![
            Cell::Text(name.into()),
            Cell::Int(s.dimension as i64),
            Cell::sig(s.resolution.dx, 3),
            Cell::Int(summary.particles as i64),
            Cell::fixed(summary.simulated_time, 3),
            Cell::Int(summary.steps as i64),
            Cell::fixed(summary.wall_seconds, 1),
            Cell::fixed(summary.particle_steps_per_second / 1e6, 3),
            Cell::Int(summary.wall_put_backs as i64),
            picture_t,
        ])?;
    }
    table.write_csv(dir.join("table.csv"))?;
    table.write_markdown(dir.join("table.md"))?;
    println!("{}", table.to_markdown());
    println!("wrote {}", dir.display());
    Ok(())
}

fn draw(dir: &Path, name: &str, t: f64, groups: &[XySeries; 2], dimension: usize) -> Result<()> {
    let (vertical, colors) = if dimension == 3 {
        ("y [m] (from above)", [[31, 119, 180], [60, 60, 60]])
    } else {
        ("height [m]", [[170, 170, 170], [31, 119, 180]])
    };
    let options = ScatterPlotOptions::new(format!("{name}, t = {t:.2} s"), "x [m]", vertical)
        .radius(1.5)
        .equal_aspect(true)
        .colors(&colors)
        .size(640, 400);
    scatter_plot(dir, name, groups, &options)?;
    Ok(())
}
