//! Opening a DEM with GDAL: band 1, scale/offset, nodata and units honoured, refused
//! with a clear reason when it cannot be trusted as heights above mean sea level.

use std::ffi::CString;
use std::path::{Path, PathBuf};

use gdal::spatial_ref::{AxisMappingStrategy, SpatialRef};
use gdal::{Dataset, DriverManager};

use super::TerrainError;
use super::frame::{LocalFrame, Wgs84Transform};
use super::grid::{ElevationGrid, NoHeight, Raster};
use super::ground::SourceGround;
use crate::coords::Wgs84;

/// A DEM held in memory in its own CRS, heights in metres AMSL (NaN = unknown).
pub struct Dem {
    pub path: PathBuf,
    pub driver: String,
    srs: SpatialRef,
    /// The native raster (geographic degrees or projected units).
    pub raster: Raster,
    /// Whether the CRS is geographic (x = longitude, y = latitude, degrees).
    pub geographic: bool,
    /// Metres per CRS linear unit (1 for metres; unused when geographic).
    pub linear_unit_m: f64,
    /// Pixels whose height lies outside [`ELEVATION_RANGE_M`] and that the file does
    /// not declare nodata (an undeclared fill value such as -3.4e38): taken as voids.
    pub undeclared_fill: UndeclaredFill,
    xf: Wgs84Transform,
}

/// Heights a DEM pixel may have, metres AMSL: below the Dead Sea shore (-430 m) and
/// above Everest (8849 m) no ground lies, so a height outside is a fill value the file
/// did not declare, and is treated as a void.
pub const ELEVATION_RANGE_M: (f64, f64) = (-500.0, 9_000.0);

/// Most pixels a DEM may have. Loading reads them as f64 and keeps them as f32, and a
/// geographic DEM is warped once more, about 20 bytes a pixel in all: 100 million
/// pixels (10 000 x 10 000) is 2 GB, the most this tool asks of a shared machine.
pub const MAX_DEM_PIXELS: usize = 100_000_000;

/// Undeclared fill values found while loading.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct UndeclaredFill {
    /// How many pixels were out of [`ELEVATION_RANGE_M`] and became voids.
    pub pixels: usize,
    /// One of those heights, to name the fill value.
    pub example_m: Option<f64>,
}

/// What `mavplan dem info` reports.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DemInfo {
    pub driver: String,
    pub crs: String,
    pub epsg: Option<u32>,
    pub width: usize,
    pub height: usize,
    pub pixel_size_m: [f64; 2],
    pub bounds_wgs84: BoundsWgs84,
    pub elevation_min_m: Option<f64>,
    pub elevation_max_m: Option<f64>,
    pub nodata_fraction: f64,
    /// Pixels that held heights no ground has (undeclared fill values), now voids.
    pub undeclared_fill: UndeclaredFill,
}

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BoundsWgs84 {
    pub west: f64,
    pub south: f64,
    pub east: f64,
    pub north: f64,
}

/// The EPSG code a CRS declares for itself, if any.
pub(crate) fn epsg_of(srs: &SpatialRef) -> Option<u32> {
    match srs.auth_name().as_deref() {
        Some("EPSG") => srs.auth_code().ok().and_then(|c| u32::try_from(c).ok()),
        _ => None,
    }
}

/// Metres per unit of a band's `unit` string; None when it is not a length.
fn band_unit_to_m(unit: &str) -> Option<f64> {
    match unit.trim().to_ascii_lowercase().as_str() {
        "" | "m" | "metre" | "meter" | "metres" | "meters" => Some(1.0),
        "ft" | "foot" | "feet" | "international foot" => Some(0.3048),
        "us-ft" | "us survey foot" | "ftus" => Some(1200.0 / 3937.0),
        _ => None,
    }
}

impl Dem {
    /// Open and read a DEM. Refuses multi-band images, rasters without georeference or
    /// CRS, rotated rasters, ellipsoidal heights and non-length units.
    pub fn open(path: &Path) -> Result<Dem, TerrainError> {
        let p = path.display().to_string();
        if !path.exists() {
            return Err(TerrainError::Open {
                path: p,
                reason: "no such file".into(),
            });
        }
        let ds = Dataset::open(path).map_err(|e| TerrainError::Open {
            path: p.clone(),
            reason: e.to_string(),
        })?;
        let bands = ds.raster_count();
        if bands != 1 {
            return Err(TerrainError::Refused {
                path: p,
                reason: format!(
                    "it has {bands} bands; a DEM has exactly one band of heights (is this an image?)"
                ),
            });
        }
        let gt = ds.geo_transform().map_err(|_| TerrainError::Refused {
            path: p.clone(),
            reason: "it has no georeference (geotransform); georeference it first".into(),
        })?;
        if gt[2] != 0.0 || gt[4] != 0.0 {
            return Err(TerrainError::Refused {
                path: p,
                reason: "it is rotated; warp it north-up first (gdalwarp)".into(),
            });
        }
        if gt[1] <= 0.0 || gt[5] >= 0.0 {
            return Err(TerrainError::Refused {
                path: p,
                reason: "its rows or columns run backwards; warp it north-up first (gdalwarp)"
                    .into(),
            });
        }
        let mut srs = match ds.spatial_ref() {
            Ok(s) if s.to_wkt().map(|w| !w.is_empty()).unwrap_or(false) => s,
            _ => {
                return Err(TerrainError::Refused {
                    path: p,
                    reason: "it has no coordinate reference system; assign one first \
                             (gdal_edit.py -a_srs)"
                        .into(),
                });
            }
        };
        srs.set_axis_mapping_strategy(AxisMappingStrategy::TraditionalGisOrder);
        // Heights must be above mean sea level, as MAVLink's AMSL altitudes are. A 3-D
        // geographic or a geocentric CRS carries ellipsoidal heights, which differ from
        // AMSL by the geoid undulation (tens of metres): refuse rather than mix them.
        if srs.is_geocentric()
            || (srs.is_geographic() && !srs.is_compound() && srs.axes_count() == 3)
        {
            return Err(TerrainError::Refused {
                path: p,
                reason: "its heights are ellipsoidal (3-D geographic CRS); convert them to \
                         mean-sea-level heights first (e.g. gdalwarp to a geoid-based vertical CRS)"
                    .into(),
            });
        }
        let geographic = srs.is_geographic();
        if !geographic && !srs.is_projected() {
            return Err(TerrainError::Refused {
                path: p,
                reason: "its CRS is neither geographic nor projected".into(),
            });
        }
        let linear_unit_m = if geographic { 1.0 } else { srs.linear_units() };

        let band = ds.rasterband(1).map_err(TerrainError::gdal("band 1"))?;
        let unit = band.unit();
        let Some(unit_m) = band_unit_to_m(&unit) else {
            return Err(TerrainError::Refused {
                path: p,
                reason: format!("its height unit '{unit}' is not a length"),
            });
        };
        let scale = band.scale().unwrap_or(1.0) * unit_m;
        let offset = band.offset().unwrap_or(0.0) * unit_m;
        let nodata = band.no_data_value();
        let is_f32 = band.band_type() == gdal::raster::GdalDataType::Float32;
        let (width, height) = ds.raster_size();
        let pixels = width.saturating_mul(height);
        if pixels > MAX_DEM_PIXELS {
            return Err(TerrainError::Refused {
                path: p,
                reason: format!(
                    "it has {width} x {height} = {pixels} pixels (about {} MB to load), more than \
                     the {MAX_DEM_PIXELS} this tool loads: crop it to the mission area \
                     (gdal_translate -projwin WEST NORTH EAST SOUTH) or coarsen it \
                     (gdalwarp -tr XRES YRES)",
                    pixels.saturating_mul(20) / 1_000_000
                ),
            });
        }
        if geographic {
            check_geographic_extent(&gt, width, height).map_err(|reason| {
                TerrainError::Refused {
                    path: p.clone(),
                    reason,
                }
            })?;
        }
        let raw = band
            .read_band_as::<f64>()
            .map_err(TerrainError::gdal("reading band 1"))?;
        let (_, raw) = raw.into_shape_and_vec();
        let (lo_m, hi_m) = ELEVATION_RANGE_M;
        let mut undeclared_fill = UndeclaredFill::default();
        let heights_m: Vec<f32> = raw
            .into_iter()
            .map(|v| {
                let is_nodata = match nodata {
                    // GDAL compares Float32 nodata at float precision: the declared
                    // value is decimal text, the pixels are f32.
                    Some(nd) if is_f32 => (v as f32) == (nd as f32),
                    Some(nd) => v == nd,
                    None => false,
                };
                if is_nodata || !v.is_finite() {
                    return f32::NAN;
                }
                let h = v * scale + offset;
                if !(lo_m..=hi_m).contains(&h) {
                    undeclared_fill.pixels += 1;
                    undeclared_fill.example_m.get_or_insert(h);
                    return f32::NAN;
                }
                h as f32
            })
            .collect();
        let raster = Raster::from_geotransform(&gt, width, height, heights_m);
        let xf = Wgs84Transform::new(&srs)?;
        Ok(Dem {
            path: path.to_path_buf(),
            driver: ds.driver().short_name(),
            srs,
            raster,
            geographic,
            linear_unit_m,
            undeclared_fill,
            xf,
        })
    }

    /// A WGS84 position in the DEM's own CRS.
    pub fn to_native(&self, p: Wgs84) -> Result<(f64, f64), TerrainError> {
        Ok(self.xf.to_crs_many(&[p])?[0])
    }

    /// A position in the DEM's own CRS in WGS84.
    fn native_to_wgs84(&self, x: f64, y: f64) -> Result<Wgs84, TerrainError> {
        Ok(self.xf.to_wgs84_many(&[(x, y)])?[0])
    }

    /// Bilinear terrain height in metres AMSL at a WGS84 position, on the DEM's own grid.
    pub fn sample(&self, p: Wgs84) -> Result<Result<f64, NoHeight>, TerrainError> {
        let (x, y) = self.to_native(p)?;
        Ok(self.raster.bilinear(x, y))
    }

    /// The height of the pixel that contains a WGS84 position (no interpolation), as
    /// `gdallocationinfo -wgs84` reports it.
    pub fn sample_nearest(&self, p: Wgs84) -> Result<Result<f64, NoHeight>, TerrainError> {
        let (x, y) = self.to_native(p)?;
        Ok(match self.raster.containing_pixel(x, y) {
            None => Err(NoHeight::Outside),
            Some((c, r)) => {
                let h = self.raster.at(c, r);
                if h.is_nan() {
                    Err(NoHeight::NoData)
                } else {
                    Ok(h as f64)
                }
            }
        })
    }

    /// The WGS84 position of a native pixel's centre.
    pub fn pixel_centre_wgs84(&self, col: usize, row: usize) -> Result<Wgs84, TerrainError> {
        let (x, y) = self.raster.pixel_centre(col, row);
        self.native_to_wgs84(x, y)
    }

    /// The DEM's WGS84 bounds, from its four outer corners (as gdalinfo reports them).
    pub fn bounds_wgs84(&self) -> Result<BoundsWgs84, TerrainError> {
        let r = &self.raster;
        let x1 = r.x0 + r.width as f64 * r.dx;
        let y1 = r.y0 - r.height as f64 * r.dy;
        let c = self
            .xf
            .to_wgs84_many(&[(r.x0, r.y0), (r.x0, y1), (x1, y1), (x1, r.y0)])?;
        let fold = |f: fn(&Wgs84) -> f64, init: f64, pick: fn(f64, f64) -> f64| {
            c.iter().map(f).fold(init, pick)
        };
        Ok(BoundsWgs84 {
            west: fold(|p| p.lon_deg, f64::MAX, f64::min),
            south: fold(|p| p.lat_deg, f64::MAX, f64::min),
            east: fold(|p| p.lon_deg, f64::MIN, f64::max),
            north: fold(|p| p.lat_deg, f64::MIN, f64::max),
        })
    }

    /// The WGS84 position of the DEM's centre.
    pub fn centre_wgs84(&self) -> Result<Wgs84, TerrainError> {
        let r = &self.raster;
        self.native_to_wgs84(
            r.x0 + 0.5 * r.width as f64 * r.dx,
            r.y0 - 0.5 * r.height as f64 * r.dy,
        )
    }

    /// Pixel size in metres (x, y): geodesic at the DEM's centre for a geographic CRS.
    pub fn pixel_size_m(&self) -> Result<[f64; 2], TerrainError> {
        let r = &self.raster;
        if !self.geographic {
            return Ok([r.dx * self.linear_unit_m, r.dy * self.linear_unit_m]);
        }
        let c = self.centre_wgs84()?;
        let east = Wgs84 {
            lat_deg: c.lat_deg,
            lon_deg: c.lon_deg + r.dx,
        };
        let north = Wgs84 {
            lat_deg: c.lat_deg + r.dy,
            lon_deg: c.lon_deg,
        };
        Ok([c.geodesic_distance_m(&east), c.geodesic_distance_m(&north)])
    }

    /// The CRS's name and EPSG code.
    pub fn crs_name(&self) -> String {
        self.srs.name().unwrap_or_else(|| "unnamed CRS".into())
    }

    pub fn epsg(&self) -> Option<u32> {
        epsg_of(&self.srs)
    }

    pub fn info(&self) -> Result<DemInfo, TerrainError> {
        let mm = self.raster.min_max_m();
        Ok(DemInfo {
            driver: self.driver.clone(),
            crs: self.crs_name(),
            epsg: self.epsg(),
            width: self.raster.width,
            height: self.raster.height,
            pixel_size_m: self.pixel_size_m()?,
            bounds_wgs84: self.bounds_wgs84()?,
            elevation_min_m: mm.map(|m| m.0),
            elevation_max_m: mm.map(|m| m.1),
            nodata_fraction: self.raster.nodata_fraction(),
            undeclared_fill: self.undeclared_fill,
        })
    }

    /// The planner's view of the terrain: an [`ElevationGrid`] in a local metric frame.
    ///
    /// A DEM already in a projected CRS in metres is used on its own grid (no
    /// resampling, so heights stay exactly the DEM's). A geographic DEM is warped by
    /// GDAL (bilinear) into the UTM zone of its centre at a cell size close to its
    /// own (the mean of its pixel's two sides in metres). Nodata stays unknown.
    pub fn elevation_grid(&self) -> Result<(ElevationGrid, LocalFrame), TerrainError> {
        let r = &self.raster;
        if self.is_local_grid() {
            let frame = LocalFrame::from_srs(self.srs.clone())?;
            return Ok((ElevationGrid { raster: r.clone() }, frame));
        }
        let centre = self.centre_wgs84()?;
        // Geographic, or projected in feet or with non-square pixels: warp into UTM.
        let frame = LocalFrame::utm_for(centre)?;
        let [px, py] = self.pixel_size_m()?;
        let cell_m = 0.5 * (px + py);
        self.check_warp_size(&frame, cell_m)?;
        let raster = self.warp_to(&frame, cell_m)?;
        Ok((ElevationGrid { raster }, frame))
    }

    /// The ground a mission over `grid` (made by [`Dem::elevation_grid`]) is checked
    /// against: None when the grid holds the DEM's own pixels, else the DEM's own
    /// raster read through `frame` (see [`SourceGround`]).
    pub fn source_ground(
        &self,
        grid: &ElevationGrid,
        frame: &LocalFrame,
    ) -> Result<Option<SourceGround>, TerrainError> {
        if self.is_local_grid() {
            return Ok(None);
        }
        let [px, py] = self.pixel_size_m()?;
        let r = &self.raster;
        let metres_per_unit = [px / r.dx, py / r.dy];
        SourceGround::new(
            r.clone(),
            &self.xf,
            frame,
            grid.extent_m(),
            metres_per_unit,
            px.min(py),
        )
        .map(Some)
    }

    /// How many cells the warped grid ([`Dem::elevation_grid`]) will have: the
    /// DEM's footprint in the local frame (its outline, 16 points a side, through OSR)
    /// at the warp's cell size. A DEM used on its own grid keeps its own pixel count.
    pub fn warped_pixels(&self) -> Result<f64, TerrainError> {
        let r = &self.raster;
        if self.is_local_grid() {
            return Ok((r.width * r.height) as f64);
        }
        let frame = LocalFrame::utm_for(self.centre_wgs84()?)?;
        let [px, py] = self.pixel_size_m()?;
        self.footprint_cells(&frame, 0.5 * (px + py))
    }

    /// Cells of `cell_m` in the bounding box of the DEM's footprint in `frame`.
    fn footprint_cells(&self, frame: &LocalFrame, cell_m: f64) -> Result<f64, TerrainError> {
        let r = &self.raster;
        let n = 16;
        let (w, h) = (r.width as f64, r.height as f64);
        let mut outline = Vec::with_capacity(4 * n);
        for k in 0..n {
            let t = k as f64 / n as f64;
            for (u, v) in [
                (t * w, 0.0),
                (w, t * h),
                ((1.0 - t) * w, h),
                (0.0, (1.0 - t) * h),
            ] {
                outline.push((r.x0 + u * r.dx, r.y0 - v * r.dy));
            }
        }
        let local = frame.to_local_many(&self.xf.to_wgs84_many(&outline)?)?;
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for (x, y) in local {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
        Ok(((x1 - x0) / cell_m).ceil() * ((y1 - y0) / cell_m).ceil())
    }

    /// Refuse before warping when the warped grid would hold more than
    /// [`MAX_DEM_PIXELS`]: a DEM's footprint in the local frame can hold more cells
    /// than the DEM has pixels (a DEM far from its UTM zone's central meridian, whose
    /// footprint turns and so fills less of its bounding box).
    fn check_warp_size(&self, frame: &LocalFrame, cell_m: f64) -> Result<(), TerrainError> {
        let pixels = self.footprint_cells(frame, cell_m)?;
        if pixels.is_nan() || pixels > MAX_DEM_PIXELS as f64 {
            return Err(TerrainError::Refused {
                path: self.path.display().to_string(),
                reason: format!(
                    "in its local metric frame at {cell_m:.1} m cells it would be about {:.0} \
                     million pixels, more than the {} million this tool warps: crop it to the \
                     mission area (gdal_translate -projwin WEST NORTH EAST SOUTH) or coarsen it \
                     (gdalwarp -tr XRES YRES)",
                    pixels / 1e6,
                    MAX_DEM_PIXELS / 1_000_000
                ),
            });
        }
        Ok(())
    }

    /// Whether the DEM is used on its own grid: projected in metres, square pixels.
    fn is_local_grid(&self) -> bool {
        let r = &self.raster;
        !self.geographic
            && (self.linear_unit_m - 1.0).abs() < 1e-12
            && (r.dx - r.dy).abs() < 1e-9 * r.dx
    }

    /// Warp the in-memory heights into `frame` at `cell_m` with gdalwarp's engine.
    ///
    /// GDAL's nodata-aware kernels are about twice as slow as its plain ones, so voids
    /// are carried in the heights themselves: they (and everything outside the DEM's
    /// footprint) become a sentinel of 1e7 m, far above any terrain, and the band is
    /// warped bilinearly with no nodata. A target cell that any void touched with a
    /// weight above 1e-7 comes out higher than the highest known terrain plus a metre
    /// and is marked unknown; a smaller weight can only raise the height by under a
    /// metre. Voids so grow by up to a pixel and never shrink, and unknown terrain is
    /// never averaged into a plausible height.
    fn warp_to(&self, frame: &LocalFrame, cell_m: f64) -> Result<Raster, TerrainError> {
        const VOID_M: f32 = 1.0e7;
        let r = &self.raster;
        let Some((_, max_known_m)) = r.min_max_m() else {
            return Err(TerrainError::Warp(
                "the DEM has no known height at all".into(),
            ));
        };
        let mem =
            DriverManager::get_driver_by_name("MEM").map_err(TerrainError::gdal("MEM driver"))?;
        let src = mem
            .create_with_band_type::<f32, _>("", r.width, r.height, 1)
            .map_err(TerrainError::gdal("MEM dataset"))?;
        let mut src = src;
        src.set_geo_transform(&[r.x0, r.dx, 0.0, r.y0, 0.0, -r.dy])
            .map_err(TerrainError::gdal("geotransform"))?;
        src.set_spatial_ref(&self.srs)
            .map_err(TerrainError::gdal("CRS"))?;
        let heights: Vec<f32> = r
            .heights_m
            .iter()
            .map(|h| if h.is_nan() { VOID_M } else { *h })
            .collect();
        write_band(&src, 1, r.width, r.height, heights)?;
        let res = format!("{cell_m}");
        let init = format!("INIT_DEST={VOID_M}");
        let args = [
            "-of",
            "MEM",
            "-ot",
            "Float32",
            "-r",
            "bilinear",
            "-t_srs",
            frame.wkt(),
            "-tr",
            &res,
            &res,
            "-tap",
            "-srcnodata",
            "None",
            "-dstnodata",
            "None",
            "-wo",
            &init,
            // Threads for the warp kernel, but no -multi: from and to memory there is
            // no I/O to overlap it with (gdalwarp on the Rainier DEM: 0.16 s without
            // it, 0.18-0.23 s with it).
            "-wo",
            "NUM_THREADS=ALL_CPUS",
            "-wm",
            "1024",
        ];
        let out = gdal_warp(&src, &args)?;
        let gt = out
            .geo_transform()
            .map_err(TerrainError::gdal("warped geotransform"))?;
        let (width, height) = out.raster_size();
        let band = out
            .rasterband(1)
            .map_err(TerrainError::gdal("warped band"))?;
        let (_, mut heights_m) = band
            .read_band_as::<f32>()
            .map_err(TerrainError::gdal("warped band"))?
            .into_shape_and_vec();
        let limit = (max_known_m + 1.0) as f32;
        for h in heights_m.iter_mut() {
            if h.is_nan() || *h > limit {
                *h = f32::NAN;
            }
        }
        Ok(Raster::from_geotransform(&gt, width, height, heights_m))
    }
}

/// A geographic DEM's corners are latitudes and longitudes: they must lie on the
/// Earth (a pixel of slack for tiles whose edges are half a pixel past a whole degree).
fn check_geographic_extent(gt: &[f64; 6], width: usize, height: usize) -> Result<(), String> {
    let (west, north) = (gt[0], gt[3]);
    let east = west + width as f64 * gt[1];
    let south = north + height as f64 * gt[5];
    let (sx, sy) = (gt[1].abs(), gt[5].abs());
    if !(south >= -90.0 - sy && north <= 90.0 + sy) {
        return Err(format!(
            "its latitudes run from {south} to {north} degrees, beyond the poles (is the \
             georeference in degrees? gdalinfo shows it)"
        ));
    }
    if !(west >= -180.0 - sx && east <= 360.0 + sx && east - west <= 360.0 + sx) {
        return Err(format!(
            "its longitudes run from {west} to {east} degrees, more than once around the Earth"
        ));
    }
    Ok(())
}

fn write_band(
    ds: &Dataset,
    index: usize,
    width: usize,
    height: usize,
    data: Vec<f32>,
) -> Result<(), TerrainError> {
    let mut band = ds.rasterband(index).map_err(TerrainError::gdal("band"))?;
    let mut buf = gdal::raster::Buffer::new((width, height), data);
    band.write((0, 0), (width, height), &mut buf)
        .map_err(TerrainError::gdal("write"))
}

/// Run GDAL's gdalwarp library entry point on one source dataset.
fn gdal_warp(src: &Dataset, args: &[&str]) -> Result<Dataset, TerrainError> {
    let cargs: Vec<CString> = args
        .iter()
        .map(|a| CString::new(*a).expect("warp arguments have no NUL"))
        .collect();
    let mut argv: Vec<*mut std::ffi::c_char> = cargs.iter().map(|c| c.as_ptr() as *mut _).collect();
    argv.push(std::ptr::null_mut());
    let dest = CString::new("").expect("no NUL");
    // SAFETY: argv is a NULL-terminated array of valid C strings that outlive the
    // call; the options are freed below; the source handle is valid for the call and
    // the returned dataset handle is owned by the `Dataset` we wrap it in.
    unsafe {
        let opts = gdal_sys::GDALWarpAppOptionsNew(argv.as_mut_ptr(), std::ptr::null_mut());
        if opts.is_null() {
            return Err(TerrainError::Warp("bad warp options".into()));
        }
        let mut srcs = [src.c_dataset()];
        let mut usage_error: std::ffi::c_int = 0;
        let h = gdal_sys::GDALWarp(
            dest.as_ptr(),
            std::ptr::null_mut(),
            1,
            srcs.as_mut_ptr(),
            opts,
            &mut usage_error,
        );
        gdal_sys::GDALWarpAppOptionsFree(opts);
        if h.is_null() {
            let msg = std::ffi::CStr::from_ptr(gdal_sys::CPLGetLastErrorMsg())
                .to_string_lossy()
                .into_owned();
            return Err(TerrainError::Warp(msg));
        }
        Ok(Dataset::from_c_dataset(h))
    }
}
