//! The shipped library `signatures/liu2023/library.jsonl`: built from the grid and machine
//! beside it, covering the paper's operating point, and reproduced exactly by rebuilding
//! a slice of its grid.

use std::path::{Path, PathBuf};

use feeddiag::library::format::parse;
use feeddiag::library::{build_cells, DefectShape, Grid, SignatureLibrary};
use feeddiag::machine::Machine;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("signatures/liu2023")
}

#[test]
fn shipped_library_matches_its_grid_and_machine() {
    let lib = SignatureLibrary::load(&dir().join("library.jsonl")).unwrap();
    assert!(lib.is_complete());
    let grid = Grid::load(&dir().join("grid.toml")).unwrap();
    assert_eq!(
        lib.header().grid,
        grid.spec,
        "grid.toml changed since the build"
    );
    assert_eq!(
        lib.header().machine,
        Machine::load(&dir().join("machine.toml")).unwrap()
    );
    assert_eq!(lib.header().machine, Machine::liu2023());
    assert_eq!(lib.len(), grid.point_count());
    assert!(lib.size_bytes() < 8_000_000, "{} bytes", lib.size_bytes());
    assert_eq!(lib.header().sample_rate_hz, 10_000.0);

    // The paper's operating point (16 rad/s, 50 N at 120 Hz, x of Eq 33) with no defect
    // and with every shape, lengths 1 to 10 mm, depths 0.001 to 1 mm.
    let at_paper: Vec<_> = lib
        .iter()
        .filter(|e| {
            let i = &e.inputs;
            i.speed_rad_s == 16.0 && i.excitation_hz == 120.0 && i.force_n == 50.0
        })
        .collect();
    assert!(at_paper.iter().any(|e| e.inputs.shape == DefectShape::None));
    for shape in [
        DefectShape::Rectangle,
        DefectShape::HalfSine,
        DefectShape::Triangle,
    ] {
        let of: Vec<_> = at_paper
            .iter()
            .filter(|e| e.inputs.shape == shape)
            .collect();
        for length in 1..=10 {
            assert!(of.iter().any(|e| e.inputs.length_mm == f64::from(length)));
        }
        for depth in [0.001, 1.0] {
            assert!(of.iter().any(|e| e.inputs.depth_mm == depth));
        }
    }
    // Features: the same schema as the extractor gives a measured window.
    let ex = lib.extractor().unwrap();
    assert_eq!(ex.len(), 10_000);
    assert_eq!(ex.schema().names, lib.schema().names);
    let e = &at_paper[0];
    assert!(e.features.get("rms").is_some_and(|r| r > 0.0));
    assert_eq!(e.features.unit("rms"), Some("m"));
}

/// Cells whose defects resolve to the same profile (deeper than the ball can fall:
/// the drop is the geometric limit) share their sweep and noise-free trajectories in a
/// build; their entries are still the shipped ones, byte for byte: rectangles 1 mm long
/// 0.032–1 mm deep (the limit is 0.0285 mm) and half-sines 5 mm long 0.316 and 1 mm
/// deep (0.264 mm), at 16 rad/s, built together.
#[test]
fn cells_of_one_profile_share_their_simulations_and_keep_their_bytes() {
    let path = dir().join("library.jsonl");
    let (_, lines) = parse(&path, &std::fs::read(&path).unwrap()).unwrap();
    let grid = Grid::load(&dir().join("grid.toml")).unwrap();
    let ns = grid.speeds_rad_s.len();
    // Defect index 1 + shape·100 + depth·10 + length.
    let cells: Vec<usize> = [61, 71, 81, 91, 185, 195]
        .iter()
        .map(|d| d * ns + 1)
        .collect();
    let rebuilt = build_cells(&grid, &cells).unwrap();
    for rec in &rebuilt {
        for e in &rec.entries {
            assert_eq!(
                lines[e.index].to_line().unwrap(),
                e.to_line().unwrap(),
                "entry {} differs",
                e.index
            );
        }
    }
}

#[test]
fn rebuilding_a_slice_reproduces_the_entries_exactly() {
    let path = dir().join("library.jsonl");
    let (header, lines) = parse(&path, &std::fs::read(&path).unwrap()).unwrap();
    let grid = Grid::load(&dir().join("grid.toml")).unwrap();
    let ns = grid.speeds_rad_s.len();
    // At 16 rad/s (speed 1): healthy, and one node of each shape.
    let cells: Vec<usize> = [0, 1 + 34, 101 + 9, 201 + 60]
        .iter()
        .map(|d| d * ns + 1)
        .collect();
    let rebuilt = build_cells(&grid, &cells).unwrap();
    let per = grid.points_per_cell();
    for rec in &rebuilt {
        assert_eq!(rec.entries.len(), per);
        for e in &rec.entries {
            let stored = &lines[e.index];
            assert_eq!(stored.index, e.index);
            assert_eq!(
                stored.to_line().unwrap(),
                e.to_line().unwrap(),
                "entry {} differs",
                e.index
            );
        }
    }
    assert_eq!(header.entries, lines.len());
}
