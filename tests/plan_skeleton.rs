//! `mavplan skeleton` writes the planner's own free mask and exactly its Zhang–Suen
//! skeleton (checked against the plain full-scan oracle).

use std::path::Path;
use std::process::Command;

use gdal::Dataset;
use mavplan::plan::free::{FreeMask, resample_factor};
use mavplan::plan::thinning::{zhang_suen, zhang_suen_full_scan};
use mavplan::terrain::Dem;

fn read_byte(path: &Path) -> (Vec<u8>, usize, usize, [f64; 6]) {
    let ds = Dataset::open(path).unwrap();
    let (w, h) = ds.raster_size();
    let gt = ds.geo_transform().unwrap();
    let band = ds.rasterband(1).unwrap();
    assert_eq!(band.band_type(), gdal::raster::GdalDataType::UInt8);
    let (_, v) = band.read_band_as::<u8>().unwrap().into_shape_and_vec();
    (v, w, h, gt)
}

#[test]
fn skeleton_tif_is_the_zhang_suen_skeleton_of_free_tif() {
    let dem = Path::new(env!("CARGO_MANIFEST_DIR")).join("dem/mt_rainier_srtm3_epsg4326.tif");
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .arg("skeleton")
        .arg("--dem")
        .arg(&dem)
        .args([
            "--alt",
            "2200",
            "--clearance",
            "150",
            "--cell",
            "391",
            "--out-dir",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (free, w, h, gt) = read_byte(&dir.path().join("free.tif"));
    let (skel, w2, h2, gt2) = read_byte(&dir.path().join("skeleton.tif"));
    assert_eq!((w, h, gt), (w2, h2, gt2));
    assert!(free.iter().all(|&v| v <= 1) && skel.iter().all(|&v| v <= 1));
    assert_eq!(skel, zhang_suen_full_scan(&free, w, h));
    // The same grid as the planner's: the free mask of the library on the DEM's grid.
    let (grid, frame) = Dem::open(&dem).unwrap().elevation_grid().unwrap();
    let mask = FreeMask::from_grid(&grid, 2200.0, 150.0, resample_factor(&grid, Some(391.0)));
    assert_eq!((mask.width, mask.height), (w, h));
    assert_eq!(mask.geo_transform(), gt);
    assert_eq!(mask.cells, free);
    // Georeferenced in the local frame.
    let ds = Dataset::open(dir.path().join("skeleton.tif")).unwrap();
    let srs = ds.spatial_ref().unwrap();
    let want = gdal::spatial_ref::SpatialRef::from_wkt(frame.wkt()).unwrap();
    assert!(srs == want, "CRS differs");
    // The graph file is GeoJSON with branch points, end points and segments.
    let gj: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("graph.geojson")).unwrap()).unwrap();
    assert_eq!(gj["type"], "FeatureCollection");
    let kinds: std::collections::HashSet<String> = gj["features"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["properties"]["kind"].as_str().unwrap().to_string())
        .collect();
    for k in ["branch_point", "end_point", "segment"] {
        assert!(kinds.contains(k), "{k} missing");
    }
    // RFC 7946 order, longitude first: the Rainier DEM spans 122 to 121 W and 46 to 47 N, so
    // every position must lie in that square with longitude first.
    for f in gj["features"].as_array().unwrap() {
        let c = &f["geometry"]["coordinates"];
        let first = if c[0].is_array() { &c[0] } else { c };
        let (lon, lat) = (first[0].as_f64().unwrap(), first[1].as_f64().unwrap());
        assert!(
            (-122.01..-120.99).contains(&lon) && (45.99..47.01).contains(&lat),
            "{c}"
        );
    }
}

/// A skeleton cell of about 1/300 of the DEM's longer side, in whole DEM cells.
fn coarse_cell_m(grid: &mavplan::terrain::ElevationGrid) -> f64 {
    grid.width().max(grid.height()).div_ceil(300) as f64 * grid.cell_m()
}

#[test]
fn active_set_equals_full_scan_on_real_masks() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("dem");
    for (name, alts) in [
        ("mt_rainier_srtm3_epsg4326.tif", [1200.0, 2200.0]),
        ("mt_everest_srtm3_voids_epsg4326.tif", [2000.0, 4500.0]),
        ("big_tujunga_srtm30m_utm11n.tif", [900.0, 1600.0]),
        ("exploradores_aster30m_utm18s.tif", [1000.0, 2000.0]),
        ("christmas_island_5m_mga48.tif", [200.0, 260.0]),
    ] {
        let (grid, _) = Dem::open(&dir.join(name))
            .unwrap()
            .elevation_grid()
            .unwrap();
        for alt in alts {
            // About 300 cells across (the oracle is slow on full-size masks), and two
            // DEM cells.
            for cell in [Some(coarse_cell_m(&grid)), Some(2.0 * grid.cell_m())] {
                let m = FreeMask::from_grid(&grid, alt, 0.0, resample_factor(&grid, cell));
                assert_eq!(
                    zhang_suen(&m.cells, m.width, m.height),
                    zhang_suen_full_scan(&m.cells, m.width, m.height),
                    "{name} at {alt} m, cell {cell:?}"
                );
            }
        }
    }
}

#[test]
fn skeleton_graphs_of_real_masks_keep_the_skeletons_connectivity() {
    use mavplan::plan::graph::SkeletonGraph;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("dem");
    let mut report = Vec::new();
    for (name, alts) in [
        ("mt_rainier_srtm3_epsg4326.tif", [1200.0, 2200.0]),
        ("mt_everest_srtm3_voids_epsg4326.tif", [2000.0, 4500.0]),
        ("big_tujunga_srtm30m_utm11n.tif", [900.0, 1600.0]),
        ("exploradores_aster30m_utm18s.tif", [1000.0, 2000.0]),
        ("christmas_island_5m_mga48.tif", [200.0, 260.0]),
    ] {
        let (grid, _) = Dem::open(&dir.join(name))
            .unwrap()
            .elevation_grid()
            .unwrap();
        for alt in alts {
            for cell in [Some(coarse_cell_m(&grid)), None] {
                let m = FreeMask::from_grid(&grid, alt, 0.0, resample_factor(&grid, cell));
                let sk = zhang_suen(&m.cells, m.width, m.height);
                let g = SkeletonGraph::build(&m, &sk, &[]);
                report.push(format!("{name} {alt}: {} dead ends", g.dead_ends));
                assert_eq!(g.dead_ends, 0, "{name} at {alt} m");
                // Nodes in one 8-connected skeleton piece are connected in the graph too.
                let (w, h) = (m.width, m.height);
                let mut piece = vec![usize::MAX; w * h];
                let mut npieces = 0;
                for s0 in 0..w * h {
                    if sk[s0] == 0 || piece[s0] != usize::MAX {
                        continue;
                    }
                    let mut stack = vec![s0];
                    piece[s0] = npieces;
                    while let Some(i) = stack.pop() {
                        let (c, r) = ((i % w) as isize, (i / w) as isize);
                        for dr in -1..=1 {
                            for dc in -1..=1 {
                                let (cc, rr) = (c + dc, r + dr);
                                if cc < 0 || rr < 0 || cc >= w as isize || rr >= h as isize {
                                    continue;
                                }
                                let j = rr as usize * w + cc as usize;
                                if sk[j] == 1 && piece[j] == usize::MAX {
                                    piece[j] = npieces;
                                    stack.push(j);
                                }
                            }
                        }
                    }
                    npieces += 1;
                }
                let mut uf: Vec<usize> = (0..g.nodes.len()).collect();
                fn find(uf: &mut [usize], x: usize) -> usize {
                    let mut x = x;
                    while uf[x] != x {
                        uf[x] = uf[uf[x]];
                        x = uf[x];
                    }
                    x
                }
                for s in &g.segments {
                    let (a, b) = (find(&mut uf, s.a), find(&mut uf, s.b));
                    uf[a] = b;
                }
                let mut root_of_piece = std::collections::HashMap::new();
                for (i, n) in g.nodes.iter().enumerate() {
                    let (c, r) = n.pixels[0];
                    let pc = piece[r * w + c];
                    let root = find(&mut uf, i);
                    let want = *root_of_piece.entry(pc).or_insert(root);
                    assert_eq!(
                        root, want,
                        "{name} at {alt} m: a skeleton piece splits in the graph"
                    );
                }
            }
        }
    }
    eprintln!("{}", report.join("\n"));
}
