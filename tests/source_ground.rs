//! The ground missions are checked against is the DEM's own surface: at any local
//! position it gives what GDAL/OSR and the DEM's own four pixels give there, not the
//! value of the resampled grid the planner works on.

use mavplan::Terrain;
use mavplan::coords::Wgs84;
use mavplan::terrain::Dem;
use rand::{Rng, SeedableRng};

const RAINIER: &str = "dem/mt_rainier_srtm3_epsg4326.tif";

#[test]
fn checked_ground_is_the_dem_itself_not_its_resampling() {
    let t = Terrain::open(RAINIER.as_ref()).unwrap();
    let dem = Dem::open(RAINIER.as_ref()).unwrap();
    let (x0, y0, x1, y1) = t.grid.extent_m();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (mut compared, mut worst_ground, mut worst_grid) = (0, 0.0f64, 0.0f64);
    for _ in 0..3000 {
        let (x, y) = (rng.random_range(x0..x1), rng.random_range(y0..y1));
        // The independent answer: this one position through OSR, then the DEM's own
        // bilinear at the geographic position.
        let p: Wgs84 = t.frame.to_wgs84(x, y).unwrap();
        let (Ok(want), Ok(got)) = (dem.sample(p).unwrap(), t.ground().elevation_m(x, y)) else {
            continue;
        };
        compared += 1;
        worst_ground = worst_ground.max((got - want).abs());
        if let Ok(g) = t.grid.elevation_m(x, y) {
            worst_grid = worst_grid.max((g - want).abs());
        }
    }
    eprintln!(
        "{compared} positions: checked ground within {worst_ground:.4} m, resampled grid within {worst_grid:.2} m"
    );
    assert!(compared > 2000, "only {compared} positions had ground");
    // A centimetre of position error on slopes of at most a few metres per metre.
    assert!(
        worst_ground < 0.05,
        "checked ground off the DEM by {worst_ground} m"
    );
    // The comparison can tell the two apart: the resampled grid is metres off.
    assert!(
        worst_grid > 1.0,
        "the resampled grid is only {worst_grid} m off"
    );
}

#[test]
fn the_ground_knows_where_the_dem_ends() {
    let t = Terrain::open(RAINIER.as_ref()).unwrap();
    let (x0, y0, _, _) = t.grid.extent_m();
    assert!(t.ground().elevation_m(x0 - 5_000.0, y0 - 5_000.0).is_err());
}
