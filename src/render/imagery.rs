//! `--imagery FILE`: a georeferenced RGB image (such as the shipped Landsat scene of
//! Everest) draped over the map's hillshade.
//!
//! ```text
//! Imagery::open(FILE)            the file's CRS, georeference and bands, checked once
//!   .drape(frame, &MapLayout)    every plot pixel's centre, local metres -> the image's
//!                                CRS (GDAL OSR) -> image pixel; the image read once,
//!                                over that window, at about the map's resolution
//!   -> Drape                     one colour (or none) per plot pixel: all the map reads
//! ```
//!
//! The file is read here, at the edge; the map's drawing only looks colours up in the
//! [`Drape`], so it stays free of I/O.

use std::path::{Path, PathBuf};

use gdal::Dataset;
use gdal::raster::{ColorInterpretation, GdalDataType, ResampleAlg};
use gdal::spatial_ref::{AxisMappingStrategy, CoordTransform, SpatialRef};

use super::{MapLayout, RenderError};
use crate::terrain::LocalFrame;

/// An RGB image opened and checked, not yet read.
pub struct Imagery {
    path: PathBuf,
    ds: Dataset,
    srs: SpatialRef,
    /// Image CRS -> pixel (column, row): the inverse of the file's geotransform.
    to_pixel: [f64; 6],
    size_px: (usize, usize),
    /// Band 4 when it is an alpha band: 0 there is no image.
    alpha_band: Option<usize>,
}

impl std::fmt::Debug for Imagery {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Imagery")
            .field("path", &self.path)
            .field("size_px", &self.size_px)
            .finish_non_exhaustive()
    }
}

/// The image resampled onto the map's plot pixels: `None` where it has no colour
/// (outside the image, nodata, transparent), where the map keeps its own tint.
#[derive(Debug, Clone, PartialEq)]
pub struct Drape {
    layout: MapLayout,
    rgb: Vec<Option<[u8; 3]>>,
}

impl Drape {
    /// The image's colour at a local position (the plot pixel containing it).
    pub fn colour_at(&self, x_m: f64, y_m: f64) -> Option<[u8; 3]> {
        let l = &self.layout;
        let (px, py) = l.to_px(x_m, y_m);
        let (c, r) = (
            (px - l.plot_x_px as f64).floor(),
            (py - l.plot_y_px as f64).floor(),
        );
        if !(c >= 0.0 && r >= 0.0 && c < l.plot_w_px as f64 && r < l.plot_h_px as f64) {
            return None;
        }
        self.rgb[r as usize * l.plot_w_px as usize + c as usize]
    }

    /// The share of the plot the image covers, 0 to 1.
    pub fn coverage(&self) -> f64 {
        let n = self.rgb.iter().filter(|c| c.is_some()).count();
        n as f64 / self.rgb.len().max(1) as f64
    }
}

fn refused(path: &Path, reason: impl Into<String>) -> RenderError {
    RenderError::Imagery {
        path: path.display().to_string(),
        reason: reason.into(),
    }
}

/// The inverse of a GDAL geotransform (pixel -> CRS), so CRS -> pixel.
fn invert(gt: &[f64; 6]) -> Option<[f64; 6]> {
    let det = gt[1] * gt[5] - gt[2] * gt[4];
    if !(det.is_finite() && det.abs() > 1e-300) {
        return None;
    }
    let (a, b, c, d) = (gt[5] / det, -gt[2] / det, -gt[4] / det, gt[1] / det);
    Some([
        -(a * gt[0] + b * gt[3]),
        a,
        b,
        -(c * gt[0] + d * gt[3]),
        c,
        d,
    ])
}

impl Imagery {
    /// Open an image and check that it can be draped: georeferenced, with a CRS, and
    /// three (or four, the fourth alpha) 8-bit bands.
    pub fn open(path: &Path) -> Result<Imagery, RenderError> {
        if !path.exists() {
            return Err(refused(path, "no such file"));
        }
        let ds = Dataset::open(path).map_err(|e| refused(path, e.to_string()))?;
        let bands = ds.raster_count();
        if bands < 3 {
            return Err(refused(
                path,
                format!(
                    "it has {bands} band(s); an RGB image has 3 (is this a DEM? give it as --dem)"
                ),
            ));
        }
        for b in 1..=3 {
            let t = ds
                .rasterband(b)
                .map_err(|e| refused(path, e.to_string()))?
                .band_type();
            if t != GdalDataType::UInt8 {
                return Err(refused(
                    path,
                    format!(
                        "band {b} holds {t:?} values; an RGB image has 8-bit bands \
                         (gdal_translate -ot Byte -scale)"
                    ),
                ));
            }
        }
        let alpha_band = (bands >= 4
            && ds
                .rasterband(4)
                .is_ok_and(|b| b.color_interpretation() == ColorInterpretation::AlphaBand))
        .then_some(4);
        let gt = ds
            .geo_transform()
            .map_err(|_| refused(path, "it has no georeference (geotransform)"))?;
        let to_pixel =
            invert(&gt).ok_or_else(|| refused(path, "its geotransform cannot be inverted"))?;
        let mut srs = match ds.spatial_ref() {
            Ok(s) if s.to_wkt().is_ok_and(|w| !w.is_empty()) => s,
            _ => {
                return Err(refused(
                    path,
                    "it has no coordinate reference system; assign one first (gdal_edit.py -a_srs)",
                ));
            }
        };
        // Easting/longitude first on both sides, whatever the EPSG axis order says.
        srs.set_axis_mapping_strategy(AxisMappingStrategy::TraditionalGisOrder);
        let size_px = ds.raster_size();
        Ok(Imagery {
            path: path.to_path_buf(),
            ds,
            srs,
            to_pixel,
            size_px,
            alpha_band,
        })
    }

    /// The image on the map's plot pixels: each pixel's centre taken from local metres
    /// to the image's CRS through GDAL, then to an image pixel. Only the window of the
    /// image the map covers is read, once, at about one image pixel per map pixel (GDAL
    /// averages a finer image down), so a large image is never read whole.
    pub fn drape(&self, frame: &LocalFrame, l: &MapLayout) -> Result<Drape, RenderError> {
        let fail =
            |what: &str, e: &dyn std::fmt::Display| refused(&self.path, format!("{what}: {e}"));
        let mut local = SpatialRef::from_wkt(frame.wkt()).map_err(|e| fail("local CRS", &e))?;
        local.set_axis_mapping_strategy(AxisMappingStrategy::TraditionalGisOrder);
        let to_image =
            CoordTransform::new(&local, &self.srs).map_err(|e| fail("CRS transform", &e))?;
        let (w, h) = (l.plot_w_px as usize, l.plot_h_px as usize);
        let (mut xs, mut ys) = (Vec::with_capacity(w * h), Vec::with_capacity(w * h));
        for r in 0..h {
            for c in 0..w {
                let (x, y) = l.to_m(l.plot_x_px + c as i32, l.plot_y_px + r as i32);
                xs.push(x);
                ys.push(y);
            }
        }
        to_image
            .transform_coords(&mut xs, &mut ys, &mut [])
            .map_err(|e| fail("the map's positions in the image's CRS", &e))?;
        let t = &self.to_pixel;
        // Fractional image pixel (column, row) of every plot pixel's centre.
        let uv: Vec<(f64, f64)> = xs
            .iter()
            .zip(&ys)
            .map(|(&x, &y)| (t[0] + t[1] * x + t[2] * y, t[3] + t[4] * x + t[5] * y))
            .collect();
        let (iw, ih) = (self.size_px.0 as f64, self.size_px.1 as f64);
        let on_image = |&(u, v): &(f64, f64)| u >= 0.0 && v >= 0.0 && u < iw && v < ih;
        let mut rgb = vec![None; w * h];
        let Some((u0, v0, u1, v1)) =
            uv.iter()
                .filter(|p| on_image(p))
                .fold(None, |acc, &(u, v)| {
                    let (a, b, c, d) = acc.unwrap_or((u, v, u, v));
                    Some((a.min(u), b.min(v), c.max(u), d.max(v)))
                })
        else {
            // The image does not reach the map: every pixel keeps the terrain's tint.
            return Ok(Drape { layout: *l, rgb });
        };
        // The window of image pixels the map covers.
        let (wx0, wy0) = (u0.floor() as usize, v0.floor() as usize);
        let (wx1, wy1) = (
            (u1.floor() as usize).min(self.size_px.0 - 1),
            (v1.floor() as usize).min(self.size_px.1 - 1),
        );
        let (ww, wh) = (wx1 - wx0 + 1, wy1 - wy0 + 1);
        // Image pixels per map pixel, between the centre pixel and its right neighbour
        // (one scale across the map: it spans a few tens of kilometres at most). Above
        // one, the window is read downsampled to about the map's resolution.
        let k = (w >= 2)
            .then(|| {
                let i = (h / 2) * w + (w / 2).min(w - 2);
                (uv[i + 1].0 - uv[i].0).hypot(uv[i + 1].1 - uv[i].1)
            })
            .filter(|s| s.is_finite())
            .unwrap_or(1.0)
            .max(1.0);
        let (bw, bh) = (
            ((ww as f64 / k).ceil() as usize).clamp(1, ww),
            ((wh as f64 / k).ceil() as usize).clamp(1, wh),
        );
        let read = |b: usize| -> Result<Vec<u8>, RenderError> {
            let band = self
                .ds
                .rasterband(b)
                .map_err(|e| fail(&format!("band {b}"), &e))?;
            let buf = band
                .read_as::<u8>(
                    (wx0 as isize, wy0 as isize),
                    (ww, wh),
                    (bw, bh),
                    Some(ResampleAlg::Average),
                )
                .map_err(|e| fail(&format!("reading band {b}"), &e))?;
            Ok(buf.into_shape_and_vec().1)
        };
        let nodata: Vec<Option<f64>> = (1..=3)
            .map(|b| self.ds.rasterband(b).ok().and_then(|b| b.no_data_value()))
            .collect();
        let bands = [read(1)?, read(2)?, read(3)?];
        let alpha = self.alpha_band.map(read).transpose()?;
        let (sx, sy) = (bw as f64 / ww as f64, bh as f64 / wh as f64);
        for (px, &(u, v)) in rgb.iter_mut().zip(&uv) {
            if !on_image(&(u, v)) {
                continue;
            }
            let bx = (((u - wx0 as f64) * sx) as usize).min(bw - 1);
            let by = (((v - wy0 as f64) * sy) as usize).min(bh - 1);
            let i = by * bw + bx;
            let c = [bands[0][i], bands[1][i], bands[2][i]];
            // Nodata where every band says so (one band at its nodata value can be a
            // real colour), and wherever the alpha band is 0.
            let is_nodata = nodata
                .iter()
                .zip(c)
                .all(|(nd, v)| nd.is_some_and(|nd| nd == v as f64));
            if is_nodata || alpha.as_ref().is_some_and(|a| a[i] == 0) {
                continue;
            }
            *px = Some(c);
        }
        Ok(Drape { layout: *l, rgb })
    }
}
