//! `mavplan skeleton`: write the free area, its Zhang–Suen skeleton and the skeleton
//! graph for inspection in QGIS — the very grid and skeleton the planner uses.

use std::path::{Path, PathBuf};

use clap::Args;
use gdal::DriverManager;
use gdal::spatial_ref::SpatialRef;

use crate::error::{CliResult, Exit, Failure, OrExit};
use crate::formats::GeoPosition;
use crate::formats::geojson::{self, Feature, FeatureCollection, Geometry};
use crate::plan::free::FreeMask;
use crate::plan::graph::{NodeKind, SkeletonGraph};
use crate::plan::skeletonize;
use crate::terrain::{Dem, LocalFrame};

#[derive(Debug, Args)]
pub struct SkeletonArgs {
    /// Any GDAL raster DEM.
    #[arg(long, value_name = "FILE")]
    pub dem: PathBuf,
    /// Skeleton altitude, metres AMSL.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub alt: f64,
    /// Skeleton cell size, metres (rounded to whole DEM cells) [default: ~300 cells across].
    #[arg(long, value_name = "M")]
    pub cell: Option<f64>,
    /// Clearance above terrain, metres.
    #[arg(long, value_name = "M", default_value_t = 0.0)]
    pub clearance: f64,
    /// Directory for free.tif, skeleton.tif and graph.geojson (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out_dir: PathBuf,
}

pub fn run(a: SkeletonArgs) -> CliResult {
    if !a.alt.is_finite() || !a.clearance.is_finite() || a.clearance < 0.0 {
        return Err(Failure::msg(
            Exit::BadInput,
            "--alt must be finite and --clearance finite and >= 0",
        ));
    }
    if let Some(c) = a.cell
        && !(c.is_finite() && c > 0.0)
    {
        return Err(Failure::msg(Exit::BadInput, "--cell must be > 0"));
    }
    let dem = Dem::open(&a.dem).or_exit(Exit::BadInput)?;
    let (grid, frame) = dem.elevation_grid().or_exit(Exit::BadInput)?;
    let sk = skeletonize(&grid, a.alt, a.clearance, a.cell);
    std::fs::create_dir_all(&a.out_dir)
        .map_err(|e| Failure::msg(Exit::Output, format!("{}: {e}", a.out_dir.display())))?;
    write_byte_tif(
        &a.out_dir.join("free.tif"),
        &sk.mask,
        &sk.mask.cells,
        &frame,
    )?;
    write_byte_tif(
        &a.out_dir.join("skeleton.tif"),
        &sk.mask,
        &sk.skeleton,
        &frame,
    )?;
    let graph = SkeletonGraph::build(&sk.mask, &sk.skeleton, &[]);
    let gj = graph_geojson(&graph, &sk.mask, &frame)?;
    crate::io_util::write_atomic(&a.out_dir.join("graph.geojson"), gj.as_bytes())
        .map_err(|e| Failure::msg(Exit::Output, format!("graph.geojson: {e}")))?;
    let skel_px = sk.skeleton.iter().filter(|&&v| v == 1).count();
    errln!(
        "skeleton: {} x {} cells of {:.1} m, {} free, {} skeleton pixels, {} nodes, {} segments",
        sk.mask.width,
        sk.mask.height,
        sk.mask.cell_m(),
        sk.mask.free_count(),
        skel_px,
        graph.nodes.len(),
        graph.segments.len()
    );
    outln!("{}", a.out_dir.display())?;
    Ok(())
}

/// A Byte GeoTIFF on the mask's grid in the local frame, written to a temporary name in
/// the same directory and renamed, so a failure leaves no partial file.
fn write_byte_tif(path: &Path, mask: &FreeMask, data: &[u8], frame: &LocalFrame) -> CliResult {
    let fail = |what: &str, e: &dyn std::fmt::Display| {
        Failure::msg(Exit::Output, format!("{}: {what}: {e}", path.display()))
    };
    let dir = path.parent().unwrap_or(Path::new("."));
    let tmp = tempfile::Builder::new()
        .prefix(".mavplan-")
        .suffix(".tif")
        .tempfile_in(dir)
        .map_err(|e| fail("temporary file", &e))?;
    let tmp_path = tmp.into_temp_path();
    {
        let drv = DriverManager::get_driver_by_name("GTiff").map_err(|e| fail("GTiff", &e))?;
        let mut ds = drv
            .create_with_band_type_with_options::<u8, _>(
                &*tmp_path,
                mask.width,
                mask.height,
                1,
                &gdal::raster::RasterCreationOptions::from_iter(["COMPRESS=DEFLATE"]),
            )
            .map_err(|e| fail("create", &e))?;
        ds.set_geo_transform(&mask.geo_transform())
            .map_err(|e| fail("geotransform", &e))?;
        let srs = SpatialRef::from_wkt(frame.wkt()).map_err(|e| fail("CRS", &e))?;
        ds.set_spatial_ref(&srs).map_err(|e| fail("CRS", &e))?;
        let mut band = ds.rasterband(1).map_err(|e| fail("band", &e))?;
        let mut buf = gdal::raster::Buffer::new((mask.width, mask.height), data.to_vec());
        band.write((0, 0), (mask.width, mask.height), &mut buf)
            .map_err(|e| fail("write", &e))?;
        ds.flush_cache().map_err(|e| fail("flush", &e))?;
    }
    tmp_path
        .persist(path)
        .map_err(|e| fail("rename", &e.error))?;
    Ok(())
}

/// Properties of the graph's features: a node (`kind` says which) or a segment.
#[derive(serde::Serialize)]
#[serde(untagged)]
enum GraphProps {
    Node {
        kind: &'static str,
        node: usize,
        pixels: usize,
    },
    Segment {
        kind: &'static str,
        segment: usize,
        a: usize,
        b: usize,
        length_m: f64,
    },
}

fn on_map(w: &crate::coords::Wgs84) -> GeoPosition {
    GeoPosition {
        at: *w,
        alt_m: None,
    }
}

/// Junctions, end points and segments as a GeoJSON FeatureCollection in WGS84,
/// through the formats module's GeoJSON types.
fn graph_geojson(
    g: &SkeletonGraph,
    mask: &FreeMask,
    frame: &LocalFrame,
) -> Result<String, Failure> {
    let fail =
        |e: &dyn std::fmt::Display| Failure::msg(Exit::Output, format!("graph.geojson: {e}"));
    let mut features = Vec::new();
    let node_xy: Vec<(f64, f64)> = g.nodes.iter().map(|n| (n.pos_m[0], n.pos_m[1])).collect();
    let node_ll = frame.to_wgs84_many(&node_xy).map_err(|e| fail(&e))?;
    for (i, (n, ll)) in g.nodes.iter().zip(&node_ll).enumerate() {
        let kind = match n.kind {
            NodeKind::Junction => "branch_point",
            NodeKind::End => "end_point",
            NodeKind::Defined => "defined_point",
            NodeKind::Mid => "mid_point",
        };
        features.push(Feature {
            geometry: Some(Geometry::Point {
                coordinates: on_map(ll),
            }),
            properties: GraphProps::Node {
                kind,
                node: i,
                pixels: n.pixels.len(),
            },
        });
    }
    for (i, s) in g.segments.iter().enumerate() {
        let xy: Vec<(f64, f64)> = s.pixels.iter().map(|&(c, r)| mask.centre_m(c, r)).collect();
        let ll = frame.to_wgs84_many(&xy).map_err(|e| fail(&e))?;
        features.push(Feature {
            geometry: Some(Geometry::LineString {
                coordinates: ll.iter().map(on_map).collect(),
            }),
            properties: GraphProps::Segment {
                kind: "segment",
                segment: i,
                a: s.a,
                b: s.b,
                length_m: s.length_m,
            },
        });
    }
    let fc: FeatureCollection<GraphProps> = FeatureCollection {
        mavplan: None,
        features,
    };
    geojson::to_text(&fc).map_err(|e| fail(&e))
}
