//! Every DEM the tool cannot trust is refused with a clear message and exit code 3.

use std::path::{Path, PathBuf};
use std::process::Command;

use gdal::DriverManager;
use gdal::spatial_ref::SpatialRef;

fn mavplan(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mavplan"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A small single-band GeoTIFF, optionally with a geotransform and a CRS.
fn make_tif(
    dir: &Path,
    name: &str,
    gt: Option<[f64; 6]>,
    srs: Option<SpatialRef>,
    bands: usize,
) -> PathBuf {
    let path = dir.join(name);
    let drv = DriverManager::get_driver_by_name("GTiff").unwrap();
    let mut ds = drv
        .create_with_band_type::<i16, _>(&path, 4, 4, bands)
        .unwrap();
    if let Some(gt) = gt {
        ds.set_geo_transform(&gt).unwrap();
    }
    if let Some(srs) = srs {
        ds.set_spatial_ref(&srs).unwrap();
    }
    drop(ds);
    path
}

fn assert_refused(file: &Path, needle: &str) {
    let f = file.to_str().unwrap();
    for args in [vec!["dem", "info", f], vec!["dem", "sample", f, "0,0"]] {
        let (code, stdout, stderr) = mavplan(&args);
        assert_eq!(code, 3, "{args:?}: {stderr}");
        assert!(stdout.is_empty(), "{args:?} printed {stdout}");
        assert!(
            stderr.to_lowercase().contains(needle),
            "{args:?}: expected '{needle}' in: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{stderr}");
    }
}

#[test]
fn bad_dems_are_refused_with_exit_3() {
    let dir = tempfile::tempdir().unwrap();
    assert_refused(&dir.path().join("missing.tif"), "no such file");

    let text = dir.path().join("notes.tif");
    std::fs::write(&text, "this is not a raster\n").unwrap();
    assert_refused(&text, "cannot open dem");

    let image = Path::new(env!("CARGO_MANIFEST_DIR")).join("dem/everest_landsat7_rgb_utm45n.tif");
    assert_refused(&image, "3 bands");

    let gt = [500_000.0, 30.0, 0.0, 5_000_000.0, 0.0, -30.0];
    assert_refused(
        &make_tif(dir.path(), "nogeo.tif", None, None, 1),
        "georeference",
    );
    assert_refused(
        &make_tif(dir.path(), "nocrs.tif", Some(gt), None, 1),
        "coordinate reference system",
    );
    let ellipsoidal = SpatialRef::from_epsg(4979).unwrap();
    let ggt = [-122.0, 0.001, 0.0, 47.0, 0.0, -0.001];
    assert_refused(
        &make_tif(
            dir.path(),
            "ellipsoidal.tif",
            Some(ggt),
            Some(ellipsoidal),
            1,
        ),
        "ellipsoidal",
    );
    let utm = SpatialRef::from_epsg(32610).unwrap();
    assert_refused(
        &make_tif(dir.path(), "two.tif", Some(gt), Some(utm), 2),
        "2 bands",
    );
}

#[test]
fn bad_coordinates_are_bad_input() {
    let dem = Path::new(env!("CARGO_MANIFEST_DIR")).join("dem/mt_rainier_srtm3_epsg4326.tif");
    let d = dem.to_str().unwrap();
    for bad in ["95,0", "46.8", "north,west", "46.8,-200"] {
        // Bad input (3) as a bad coordinate is in every command (README, exit codes).
        let (code, _, stderr) = mavplan(&["dem", "sample", d, bad]);
        assert_eq!(code, 3, "{bad}: {stderr}");
    }
    // A point outside the DEM is reported as such, not as a height of 0.
    let (code, stdout, _) = mavplan(&["dem", "sample", "--json", d, "10,10"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(v[0]["elevation_m"].is_null(), "{stdout}");
}
