//! The local metric frame: round trips, distances against geodesics, and the
//! elevation grid against the DEM it was warped from.

use mavplan::Wgs84;
use mavplan::terrain::{Dem, LocalFrame, NoHeight};
use rand::{Rng, SeedableRng};

fn dem(name: &str) -> Dem {
    Dem::open(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("dem")
            .join(name),
    )
    .unwrap()
}

#[test]
fn wgs84_local_wgs84_round_trip_within_a_millimetre() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for centre in [
        (46.5, -121.5),
        (-46.55, -73.2),
        (27.5, 86.5),
        (-10.49, 105.63),
    ] {
        let c = Wgs84::new(centre.0, centre.1).unwrap();
        let f = LocalFrame::utm_for(c).unwrap();
        for _ in 0..200 {
            let p = Wgs84::new(
                c.lat_deg + rng.random_range(-0.5..0.5),
                c.lon_deg + rng.random_range(-0.5..0.5),
            )
            .unwrap();
            let (x, y) = f.to_local(p).unwrap();
            let q = f.to_wgs84(x, y).unwrap();
            assert!(p.geodesic_distance_m(&q) < 1e-3, "{p} -> {q}");
        }
    }
}

#[test]
fn local_distances_match_geodesics_within_0_1_percent_over_50_km() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for name in [
        "mt_rainier_srtm3_epsg4326.tif",
        "mt_everest_srtm3_voids_epsg4326.tif",
        "big_tujunga_srtm30m_utm11n.tif",
        "exploradores_aster30m_utm18s.tif",
        "christmas_island_5m_mga48.tif",
    ] {
        let d = dem(name);
        let (_, frame) = d.elevation_grid().unwrap();
        let c = d.centre_wgs84().unwrap();
        for _ in 0..50 {
            // A 50 km line through the DEM's centre in a random direction.
            let bearing: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let dlat = 25_000.0 * bearing.cos() / 111_000.0;
            let dlon = 25_000.0 * bearing.sin() / (111_000.0 * c.lat_deg.to_radians().cos());
            let a = Wgs84::new(c.lat_deg - dlat, c.lon_deg - dlon).unwrap();
            let b = Wgs84::new(c.lat_deg + dlat, c.lon_deg + dlon).unwrap();
            let (ax, ay) = frame.to_local(a).unwrap();
            let (bx, by) = frame.to_local(b).unwrap();
            let local = ((bx - ax).powi(2) + (by - ay).powi(2)).sqrt();
            let geo = a.geodesic_distance_m(&b);
            assert!(
                ((local - geo) / geo).abs() < 1e-3,
                "{name}: local {local} vs geodesic {geo}"
            );
        }
    }
}

#[test]
fn elevation_grid_follows_the_dem() {
    // Projected DEMs keep their own grid exactly; geographic ones are warped, and the
    // warped heights must stay within the DEM's local range.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for name in [
        "mt_rainier_srtm3_epsg4326.tif",
        "big_tujunga_srtm30m_utm11n.tif",
    ] {
        let d = dem(name);
        let (grid, frame) = d.elevation_grid().unwrap();
        let b = d.bounds_wgs84().unwrap();
        let mut checked = 0;
        let mut sum_abs = 0.0;
        while checked < 300 {
            let p = Wgs84::new(
                rng.random_range(b.south..b.north),
                rng.random_range(b.west..b.east),
            )
            .unwrap();
            let (x, y) = frame.to_local(p).unwrap();
            let (Ok(g), Ok(h)) = (grid.elevation_m(x, y), d.sample(p).unwrap()) else {
                continue;
            };
            checked += 1;
            sum_abs += (g - h).abs();
            // Both are bilinear over ~60-90 m cells of steep terrain: agree to within the
            // relief of one cell, which on these DEMs is below 150 m; on the native grid
            // they agree exactly.
            let tol = if d.geographic { 150.0 } else { 1e-6 };
            assert!((g - h).abs() <= tol, "{name} at {p}: grid {g} vs dem {h}");
        }
        assert!(
            sum_abs / checked as f64 <= 15.0,
            "{name}: mean |grid - dem| {}",
            sum_abs / 300.0
        );
        // Outside the DEM there is no height, never 0.
        assert_eq!(grid.elevation_m(-1e7, -1e7), Err(NoHeight::Outside));
    }
}

#[test]
fn warping_keeps_voids_unknown_and_known_terrain_known() {
    // A geographic 200 x 200 DEM of 3" pixels with a 20 x 20 void in the middle and a
    // plane of heights elsewhere (h = 1000 + col): after warping to UTM every point
    // well inside the void is unknown, every point two pixels clear of it is known,
    // and the plane comes back as the plane.
    use gdal::DriverManager;
    use gdal::spatial_ref::SpatialRef;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("void.tif");
    let n = 200usize;
    let px = 1.0 / 1200.0;
    let (lon0, lat0) = (-121.5, 46.9);
    {
        let drv = DriverManager::get_driver_by_name("GTiff").unwrap();
        let mut ds = drv.create_with_band_type::<f32, _>(&path, n, n, 1).unwrap();
        ds.set_geo_transform(&[lon0, px, 0.0, lat0, 0.0, -px])
            .unwrap();
        ds.set_spatial_ref(&SpatialRef::from_epsg(4326).unwrap())
            .unwrap();
        let mut band = ds.rasterband(1).unwrap();
        band.set_no_data_value(Some(-9999.0)).unwrap();
        let mut data = vec![0f32; n * n];
        for r in 0..n {
            for c in 0..n {
                let void = (90..110).contains(&r) && (90..110).contains(&c);
                data[r * n + c] = if void { -9999.0 } else { 1000.0 + c as f32 };
            }
        }
        let mut buf = gdal::raster::Buffer::new((n, n), data);
        band.write((0, 0), (n, n), &mut buf).unwrap();
    }
    let d = Dem::open(&path).unwrap();
    let (grid, frame) = d.elevation_grid().unwrap();
    let at = |c: f64, r: f64| {
        let p = Wgs84::new(lat0 - r * px, lon0 + c * px).unwrap();
        let (x, y) = frame.to_local(p).unwrap();
        grid.elevation_m(x, y)
    };
    for r in 92..108 {
        for c in 92..108 {
            assert_eq!(
                at(c as f64 + 0.5, r as f64 + 0.5),
                Err(NoHeight::NoData),
                "void {c},{r}"
            );
        }
    }
    for (c, r) in [
        (50.5, 50.5),
        (87.5, 100.5),
        (112.5, 100.5),
        (100.5, 87.0),
        (150.2, 20.7),
    ] {
        let h = at(c, r).unwrap_or_else(|e| panic!("known terrain at {c},{r}: {e}"));
        // The plane h = 1000 + (column centre index) = 999.5 + c, to within a metre
        // (bilinear over a plane is exact up to the UTM grid's slight rotation).
        assert!((h - (999.5 + c)).abs() < 1.0, "{c},{r}: {h}");
    }
}

#[test]
fn the_warped_size_is_known_before_warping() {
    // A UTM zone 10 DEM of 100 x 50 oblong pixels, 30 m x 60 m: 3000 m square. It is
    // warped (its pixels are not square) into its own zone at the mean pixel side,
    // 45 m: ceil(3000 / 45) = 67 cells a side, 4489 in all, before any warping.
    use gdal::DriverManager;
    use gdal::spatial_ref::SpatialRef;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("oblong.tif");
    let (w, h) = (100usize, 50usize);
    {
        let drv = DriverManager::get_driver_by_name("GTiff").unwrap();
        let mut ds = drv.create_with_band_type::<f32, _>(&path, w, h, 1).unwrap();
        ds.set_geo_transform(&[600_000.0, 30.0, 0.0, 5_200_000.0, 0.0, -60.0])
            .unwrap();
        ds.set_spatial_ref(&SpatialRef::from_epsg(32610).unwrap())
            .unwrap();
        let mut band = ds.rasterband(1).unwrap();
        let mut buf = gdal::raster::Buffer::new((w, h), vec![500f32; w * h]);
        band.write((0, 0), (w, h), &mut buf).unwrap();
    }
    let d = Dem::open(&path).unwrap();
    let est = d.warped_pixels().unwrap();
    assert_eq!(est, 4489.0);
    // GDAL's own grid, aligned to whole cells, has at most one more row and column.
    let (grid, _) = d.elevation_grid().unwrap();
    let n = (grid.width() * grid.height()) as f64;
    assert!(
        (4489.0..=68.0 * 68.0).contains(&n),
        "{} x {}",
        grid.width(),
        grid.height()
    );
}
