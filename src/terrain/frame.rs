//! The local metric frame the planner works in, and WGS84 <-> local conversions
//! through GDAL/OSR (never a hand-written projection).

use gdal::spatial_ref::{AxisMappingStrategy, CoordTransform, SpatialRef};

use super::TerrainError;
use crate::coords::Wgs84;

/// A projected CRS in metres (a UTM zone or the DEM's own projected CRS) with the
/// transforms to and from WGS84. Axis order is longitude, latitude (traditional GIS
/// order) on the WGS84 side, easting, northing on the local side.
///
/// The frame itself holds no GDAL handle, so it is `Send + Sync` and missions can be
/// checked on several threads at once: an OGR coordinate transformation must not be
/// used by two threads together, so each thread makes its own from the WKT on first
/// use and keeps it (see `with_transform`).
#[derive(Clone)]
pub struct LocalFrame {
    /// The CRS as OSR writes it (WKT1 with its authority codes), from which each thread
    /// makes its own transforms. (PROJJSON would be read back through a name lookup in
    /// proj.db, some 30 ms each time.)
    wkt: String,
    epsg: Option<u32>,
    /// Which transforms of a thread's cache are this frame's: frames made apart get
    /// different ids, clones share theirs (same WKT).
    id: u64,
}

/// Transforms a thread keeps, most recently used first; a thread seldom uses more than
/// one or two frames, and one dropped from the cache is only made again.
const TRANSFORMS_PER_THREAD: usize = 4;

/// How many positions [`LocalFrame::to_local`] remembers per thread before it starts
/// over (a mission has tens of them, its variants a few thousand).
const TO_LOCAL_MEMO_MAX: usize = 1 << 14;

/// (frame id, latitude bits, longitude bits) -> local metres.
type ToLocalMemo =
    std::collections::HashMap<(u64, u64, u64), (f64, f64), foldhash::fast::FixedState>;

thread_local! {
    static TRANSFORMS: std::cell::RefCell<Vec<(u64, std::rc::Rc<Wgs84Transform>)>> =
        const { std::cell::RefCell::new(Vec::new()) };
    static TO_LOCAL_MEMO: std::cell::RefCell<ToLocalMemo> =
        std::cell::RefCell::new(ToLocalMemo::default());
}

/// Runs `f` with this thread's transforms for `frame`, made from its WKT if the thread
/// has none yet.
fn with_transform<T>(
    frame: &LocalFrame,
    f: impl FnOnce(&Wgs84Transform) -> Result<T, TerrainError>,
) -> Result<T, TerrainError> {
    let cached = TRANSFORMS.with_borrow_mut(|v| {
        let i = v.iter().position(|(id, _)| *id == frame.id)?;
        let hit = v.remove(i);
        let xf = hit.1.clone();
        v.insert(0, hit);
        Some(xf)
    });
    let xf = match cached {
        Some(xf) => xf,
        None => {
            let mut srs = SpatialRef::from_wkt(&frame.wkt).map_err(TerrainError::gdal("WKT"))?;
            srs.set_axis_mapping_strategy(AxisMappingStrategy::TraditionalGisOrder);
            let xf = std::rc::Rc::new(Wgs84Transform::new(&srs)?);
            TRANSFORMS.with_borrow_mut(|v| {
                v.insert(0, (frame.id, xf.clone()));
                v.truncate(TRANSFORMS_PER_THREAD);
            });
            xf
        }
    };
    f(&xf)
}

impl std::fmt::Debug for LocalFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LocalFrame")
            .field("epsg", &self.epsg)
            .finish_non_exhaustive()
    }
}

/// WGS84 geographic with longitude first, whatever the EPSG axis order says.
pub(crate) fn wgs84_srs() -> Result<SpatialRef, TerrainError> {
    let mut srs = SpatialRef::from_epsg(4326).map_err(TerrainError::gdal("EPSG:4326"))?;
    srs.set_axis_mapping_strategy(AxisMappingStrategy::TraditionalGisOrder);
    Ok(srs)
}

/// EPSG code of the WGS84 / UTM zone that contains a position (326zz north, 327zz south).
pub fn utm_epsg_for(p: Wgs84) -> u32 {
    let zone = (((p.lon_deg + 180.0) / 6.0).floor() as i64).clamp(0, 59) as u32 + 1;
    if p.lat_deg >= 0.0 {
        32600 + zone
    } else {
        32700 + zone
    }
}

/// A CRS paired with WGS84 (longitude, latitude order), and the transforms both ways.
pub(crate) struct Wgs84Transform {
    to_crs: CoordTransform,
    to_wgs84: CoordTransform,
}

impl Wgs84Transform {
    /// `srs` must already use traditional GIS axis order.
    pub(crate) fn new(srs: &SpatialRef) -> Result<Self, TerrainError> {
        let wgs = wgs84_srs()?;
        Ok(Wgs84Transform {
            to_crs: CoordTransform::new(&wgs, srs).map_err(TerrainError::gdal("transform"))?,
            to_wgs84: CoordTransform::new(srs, &wgs).map_err(TerrainError::gdal("transform"))?,
        })
    }

    /// WGS84 positions -> CRS coordinates (one GDAL call).
    pub(crate) fn to_crs_many(&self, pts: &[Wgs84]) -> Result<Vec<(f64, f64)>, TerrainError> {
        let mut x: Vec<f64> = pts.iter().map(|p| p.lon_deg).collect();
        let mut y: Vec<f64> = pts.iter().map(|p| p.lat_deg).collect();
        self.to_crs
            .transform_coords(&mut x, &mut y, &mut [])
            .map_err(TerrainError::gdal("WGS84 -> CRS"))?;
        Ok(x.into_iter().zip(y).collect())
    }

    /// CRS coordinates -> WGS84 positions (one GDAL call).
    pub(crate) fn to_wgs84_many(&self, pts: &[(f64, f64)]) -> Result<Vec<Wgs84>, TerrainError> {
        let mut x: Vec<f64> = pts.iter().map(|p| p.0).collect();
        let mut y: Vec<f64> = pts.iter().map(|p| p.1).collect();
        self.to_wgs84
            .transform_coords(&mut x, &mut y, &mut [])
            .map_err(TerrainError::gdal("CRS -> WGS84"))?;
        Ok(x.into_iter()
            .zip(y)
            .map(|(lon, lat)| Wgs84 {
                lat_deg: lat,
                lon_deg: lon,
            })
            .collect())
    }
}

impl LocalFrame {
    /// The WGS84 / UTM zone frame centred on `centre`'s zone.
    pub fn utm_for(centre: Wgs84) -> Result<Self, TerrainError> {
        let epsg = utm_epsg_for(centre);
        let srs = SpatialRef::from_epsg(epsg).map_err(TerrainError::gdal("UTM zone"))?;
        Self::from_srs(srs)
    }

    /// A frame in an existing projected CRS (metres).
    pub fn from_srs(mut srs: SpatialRef) -> Result<Self, TerrainError> {
        srs.set_axis_mapping_strategy(AxisMappingStrategy::TraditionalGisOrder);
        static NEXT_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let frame = LocalFrame {
            wkt: srs.to_wkt().map_err(TerrainError::gdal("WKT"))?,
            epsg: super::dem::epsg_of(&srs),
            id: NEXT_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
        };
        // Made now on this thread, so a CRS OSR cannot transform is refused here.
        with_transform(&frame, |_| Ok(()))?;
        Ok(frame)
    }

    /// The frame's CRS as WKT.
    pub fn wkt(&self) -> &str {
        &self.wkt
    }

    pub fn epsg(&self) -> Option<u32> {
        self.epsg
    }

    /// WGS84 -> local metres (easting, northing). Remembered per thread: the mission
    /// step builds the flights of thousands of climb-out variants, which share all but
    /// their first few positions, and one GDAL call per position was a tenth of a
    /// plan's time (Rainier). The same position gives the same bits either way.
    pub fn to_local(&self, p: Wgs84) -> Result<(f64, f64), TerrainError> {
        let key = (self.id, p.lat_deg.to_bits(), p.lon_deg.to_bits());
        if let Some(xy) = TO_LOCAL_MEMO.with_borrow(|m| m.get(&key).copied()) {
            return Ok(xy);
        }
        let xy = self.to_local_many(&[p])?[0];
        TO_LOCAL_MEMO.with_borrow_mut(|m| {
            if m.len() >= TO_LOCAL_MEMO_MAX {
                m.clear();
            }
            m.insert(key, xy);
        });
        Ok(xy)
    }

    /// Many WGS84 positions at once (one GDAL call).
    pub fn to_local_many(&self, pts: &[Wgs84]) -> Result<Vec<(f64, f64)>, TerrainError> {
        with_transform(self, |xf| xf.to_crs_many(pts))
    }

    /// Local metres -> WGS84.
    pub fn to_wgs84(&self, x_m: f64, y_m: f64) -> Result<Wgs84, TerrainError> {
        Ok(self.to_wgs84_many(&[(x_m, y_m)])?[0])
    }

    /// Many local positions at once (one GDAL call).
    pub fn to_wgs84_many(&self, pts: &[(f64, f64)]) -> Result<Vec<Wgs84>, TerrainError> {
        with_transform(self, |xf| xf.to_wgs84_many(pts))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_remembered_position_is_the_one_gdal_gives_and_frames_do_not_share_them() {
        let p = Wgs84::new(46.85, -121.76).unwrap();
        let utm = LocalFrame::utm_for(p).unwrap();
        let first = utm.to_local(p).unwrap();
        assert_eq!(utm.to_local(p).unwrap(), first);
        assert_eq!(utm.to_local_many(&[p]).unwrap()[0], first);
        // Another frame (the next UTM zone east) converts the same position afresh.
        let east = LocalFrame::from_srs(SpatialRef::from_epsg(32611).unwrap()).unwrap();
        let there = east.to_local(p).unwrap();
        assert_eq!(there, east.to_local_many(&[p]).unwrap()[0]);
        assert!((there.0 - first.0).abs() > 1000.0, "{there:?} {first:?}");
    }

    #[test]
    fn utm_zone_selection() {
        // Mt Rainier is in zone 10N, Big Tujunga 11N, Exploradores 18S, Everest 45N.
        assert_eq!(utm_epsg_for(Wgs84::new(46.85, -121.76).unwrap()), 32610);
        assert_eq!(utm_epsg_for(Wgs84::new(34.3, -118.1).unwrap()), 32611);
        assert_eq!(utm_epsg_for(Wgs84::new(-46.55, -73.2).unwrap()), 32718);
        assert_eq!(utm_epsg_for(Wgs84::new(27.99, 86.92).unwrap()), 32645);
    }

    #[test]
    fn a_frame_converts_alike_on_every_thread() {
        // Each thread makes its own transforms from the frame's WKT: they must agree
        // with the creating thread's to the bit, both ways, and a clone with them.
        let f = LocalFrame::utm_for(Wgs84::new(46.85, -121.76).unwrap()).unwrap();
        let p = Wgs84::new(46.99, -121.92).unwrap();
        let here = (
            f.to_local(p).unwrap(),
            f.to_wgs84(590_000.0, 5_200_000.0).unwrap(),
        );
        let g = f.clone();
        let there = std::thread::scope(|s| {
            s.spawn(|| {
                (
                    f.to_local(p).unwrap(),
                    g.to_wgs84(590_000.0, 5_200_000.0).unwrap(),
                )
            })
            .join()
            .unwrap()
        });
        assert_eq!(here.0, there.0);
        assert_eq!(here.1, there.1);
        // A frame made apart (another zone) never gets this one's transforms.
        let other = LocalFrame::utm_for(Wgs84::new(46.85, -115.0).unwrap()).unwrap();
        assert_ne!(other.to_local(p).unwrap(), here.0);
    }

    #[test]
    fn known_utm_coordinates() {
        // The central meridian of zone 10 (-123 deg) at the equator is easting 500 000 m,
        // northing 0 by the definition of UTM.
        let f = LocalFrame::utm_for(Wgs84::new(0.0, -123.0).unwrap()).unwrap();
        let (x, y) = f.to_local(Wgs84::new(0.0, -123.0).unwrap()).unwrap();
        assert!((x - 500_000.0).abs() < 1e-6 && y.abs() < 1e-6, "{x} {y}");
    }
}
