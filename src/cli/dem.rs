//! `mavplan dem info` and `mavplan dem sample`.

use std::path::PathBuf;

use clap::{Args, Subcommand};

use crate::coords::Wgs84;
use crate::error::{CliResult, Exit, Failure, OrExit};
use crate::terrain::Dem;

#[derive(Debug, Subcommand)]
pub enum DemCommand {
    /// Driver, CRS, size, pixel size, WGS84 bounds, elevation range and nodata share.
    Info(InfoArgs),
    /// Bilinear terrain height (metres AMSL) at WGS84 points.
    Sample(SampleArgs),
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// Any GDAL raster DEM (GeoTIFF, SRTM .hgt, DTED, VRT ...).
    pub file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct SampleArgs {
    pub file: PathBuf,
    /// Points as LAT,LON in decimal degrees (negative values allowed; --json may come
    /// before or after them).
    #[arg(required = true, allow_hyphen_values = true, value_name = "LAT,LON")]
    pub points: Vec<String>,
    #[arg(long)]
    pub json: bool,
}

/// The points, and whether `--json` was among them. The point list takes values that
/// start with '-' (southern and western coordinates), so clap hands an option written
/// after the points over as a point; it is picked out here. A bad point is bad input
/// (exit 3), as a bad coordinate is everywhere else.
fn points_and_json(a: &SampleArgs) -> CliResult<(Vec<Wgs84>, bool)> {
    let mut json = a.json;
    let mut points = Vec::with_capacity(a.points.len());
    for s in &a.points {
        if s == "--json" {
            json = true;
        } else if s.starts_with("--") {
            return Err(Failure::msg(
                Exit::Usage,
                format!("'{s}' is not an option of dem sample (only --json)"),
            ));
        } else {
            points.push(
                s.parse::<Wgs84>()
                    .map_err(|e| Failure::msg(Exit::BadInput, format!("point '{s}': {e}")))?,
            );
        }
    }
    if points.is_empty() {
        return Err(Failure::msg(Exit::Usage, "give at least one LAT,LON point"));
    }
    Ok((points, json))
}

pub fn run(cmd: DemCommand) -> CliResult {
    match cmd {
        DemCommand::Info(a) => info(a),
        DemCommand::Sample(a) => sample(a),
    }
}

fn info(a: InfoArgs) -> CliResult {
    let dem = Dem::open(&a.file).or_exit(Exit::BadInput)?;
    let info = dem.info().or_exit(Exit::BadInput)?;
    if a.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&info).expect("plain data serializes")
        )?;
        return Ok(());
    }
    let b = info.bounds_wgs84;
    outln!("file:        {}", a.file.display())?;
    outln!("driver:      {}", info.driver)?;
    match info.epsg {
        Some(e) => outln!("crs:         {} (EPSG:{e})", info.crs)?,
        None => outln!("crs:         {}", info.crs)?,
    }
    outln!("size:        {} x {} pixels", info.width, info.height)?;
    outln!(
        "pixel size:  {:.2} x {:.2} m",
        info.pixel_size_m[0],
        info.pixel_size_m[1]
    )?;
    outln!(
        "bounds:      west {:.6}  south {:.6}  east {:.6}  north {:.6} (WGS84 degrees)",
        b.west,
        b.south,
        b.east,
        b.north
    )?;
    match (info.elevation_min_m, info.elevation_max_m) {
        (Some(lo), Some(hi)) => outln!("elevation:   {lo} .. {hi} m AMSL")?,
        _ => outln!("elevation:   no known pixel")?,
    }
    outln!("nodata:      {:.2} %", info.nodata_fraction * 100.0)?;
    let fill = info.undeclared_fill;
    if let Some(v) = fill.example_m {
        let (lo, hi) = crate::terrain::dem::ELEVATION_RANGE_M;
        outln!(
            "fill:        {} pixels held heights outside {lo} .. {hi} m (e.g. {v:e} m), an \
             undeclared nodata value: counted as nodata (declare it with gdal_edit.py -a_nodata)",
            fill.pixels
        )?;
    }
    Ok(())
}

#[derive(serde::Serialize)]
struct Sampled {
    lat: f64,
    lon: f64,
    elevation_m: Option<f64>,
}

fn sample(a: SampleArgs) -> CliResult {
    let (points, json) = points_and_json(&a)?;
    let dem = Dem::open(&a.file).or_exit(Exit::BadInput)?;
    let mut out = Vec::with_capacity(points.len());
    for p in &points {
        let h = dem.sample(*p).or_exit(Exit::BadInput)?;
        out.push((p, h));
    }
    if json {
        let rows: Vec<Sampled> = out
            .iter()
            .map(|(p, h)| Sampled {
                lat: p.lat_deg,
                lon: p.lon_deg,
                elevation_m: h.ok(),
            })
            .collect();
        outln!(
            "{}",
            serde_json::to_string_pretty(&rows).expect("plain data serializes")
        )?;
    } else {
        for (p, h) in out {
            match h {
                Ok(v) => outln!("{p}\t{v:.2} m")?,
                Err(why) => outln!("{p}\t{why}")?,
            }
        }
    }
    Ok(())
}
